"""Simulate the planning history: ordinary SUMO days whose trips the static plan is made from.

    python -m scenarios.planning_history [--scenario FILE] [--days N] [--until HH:MM] [--out DIR]

Each ordinary day is the scenario run in static mode (competent baseline, ECP-planned, so the
history does not depend on itself; with ``[planning] history_buses`` regular buses when set, so
it does not depend on the evaluated fleet either) with a seed from :func:`history_seeds`, disjoint from the
evaluated seeds. The trips that drove their whole route give per line and hourly band the
running times and battery energies, the idle buses' SOC the parked draw
(:mod:`scheduler.history`). Writes ``history_trips.parquet`` and ``history.json`` (seeds,
parked draw) into ``--out`` (default ``out/history``); :func:`load_history` reads them back.

The main job (``[planning] energy_source = "history"``) calls :func:`cached_history`: the history
of the scenario as it stands (every key but the seed and ``energy_source``, and ``--until``; the
evaluated ``fleet.buses`` replaced by ``history_buses`` when that is set) lives
in ``<cache>/history/<hash>/`` (``$EBUS_CACHE``, default ``~/.cache/ebus-testbed``, as the
networks); it is simulated once (``history_days`` static SUMO days, one process per core) and
read back afterwards. ``energy_source = "history"`` is the default, so the first run of a
scenario pays for its history. The hash includes the simulating code (:func:`code_digest`).
"""
from __future__ import annotations

import argparse
import dataclasses
import fcntl
import hashlib
import json
import multiprocessing
import os
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Callable

import pandas as pd

from ecp.errors import InputError
from scheduler.history import PlanningHistory, parked_power_from_soc, trips_from_day
from scenarios.config import Scenario, default_scenario, load_scenario
from sumo_nets.cache import cache_root

#: history seeds start here, far from the evaluated seeds (1, 2, ... in the sweeps)
HISTORY_SEED_BASE = 10_000


def history_seeds(n_days: int, base: int = HISTORY_SEED_BASE) -> tuple[int, ...]:
    """Seeds of ``n_days`` ordinary days: ``base, base + 1, ...``."""
    if n_days < 1:
        raise InputError(f"--days: must be >= 1, got {n_days}")
    return tuple(range(base, base + n_days))


#: one ordinary day: (scenario with its seed, work directory, until) -> (trip table, SOC samples,
#: pack capacity [J]); the main job's :func:`scenarios.app.history_day`
DayRunner = Callable[[Scenario, Path, "str | None"], tuple[pd.DataFrame, pd.DataFrame, float]]


def history_scenario(scenario: Scenario) -> Scenario:
    """The scenario an ordinary day of its history runs: planned on the ECP (so the history does
    not depend on itself) with ``planning.history_buses`` regular buses when that is set (the
    history then does not depend on the evaluated ``fleet.buses``)."""
    planning = dataclasses.replace(scenario.planning, energy_source="ecp")
    ordinary = dataclasses.replace(scenario, planning=planning)
    if scenario.planning.history_buses is not None:
        ordinary = ordinary.replace(**{"fleet.buses": scenario.planning.history_buses})
    return ordinary


def simulate_history(scenario, seeds, out: Path, until: str | None, run_day: DayRunner,
                     workers: int = 1) -> PlanningHistory:
    """Run one ordinary day per seed (static mode, ECP planning) and collect the history.

    ``workers`` > 1 runs the days in that many spawned processes (one SUMO each); the history
    is the same as with one (the days are collected in seed order)."""
    ordinary = history_scenario(scenario)
    days = [(ordinary.replace(seed=int(seed)), out / f"seed_{seed}", until) for seed in seeds]
    if workers > 1 and len(days) > 1:
        with ProcessPoolExecutor(min(workers, len(days)), mp_context=multiprocessing.get_context("spawn")) as pool:
            results = list(pool.map(run_day, *zip(*days)))
    else:
        results = [run_day(*day) for day in days]
    rule = scenario.parked
    keep_warm_s = rule.keep_warm_s if rule.rule == "operator" else None
    trips = [trips_from_day(per_trip, capacity_j) for per_trip, _, capacity_j in results]
    parked = [parked_power_from_soc(soc, capacity_j, keep_warm_s) for _, soc, capacity_j in results]
    return PlanningHistory(pd.concat(trips, ignore_index=True), float(sum(parked) / len(parked)),
                           tuple(int(s) for s in seeds))


#: the packages whose code simulates a history day (the key hashes their sources)
SIMULATING_PACKAGES = ("ebus", "ecp", "scenarios", "scheduler", "sumo_nets")
_ROOT = Path(__file__).resolve().parents[1]


def code_digest(root: Path = _ROOT, packages=SIMULATING_PACKAGES) -> str:
    """SHA-256 over the ``.py`` sources of ``packages`` under ``root`` (path and bytes, sorted)
    and SUMO's version: a history simulated by other code is not reused."""
    from importlib.metadata import version  # noqa: PLC0415

    h = hashlib.sha256(version("eclipse-sumo").encode())
    for pkg in packages:
        for f in sorted((Path(root) / pkg).rglob("*.py")):
            h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def history_key(scenario: Scenario, until: str | None, code: str | None = None) -> str:
    """What the history depends on: the scenario its days run (:func:`history_scenario`) without
    its seed, energy source, ``history_buses`` (already in ``fleet.buses``) and ``[dynamic]`` (the
    days run the static plan: no dispatcher setting reaches them), ``until`` and the simulating
    code (``code``: :func:`code_digest` by default). With ``history_buses`` set, scenarios that
    differ only in ``fleet.buses`` share one history, and ablations of the dispatcher share one."""
    data = history_scenario(scenario).to_dict()
    data["meta"].pop("seed", None)
    data["planning"].pop("energy_source", None)
    data["planning"].pop("history_buses", None)
    data.pop("dynamic", None)
    text = json.dumps({"scenario": data, "until": until, "code": code if code is not None else code_digest()},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def cached_history(scenario: Scenario, until: str | None, run_day: DayRunner,
                   cache_dir=None, progress=print, workers: int | None = None
                   ) -> tuple[PlanningHistory, Path, float]:
    """The scenario's planning history from the cache, simulated first if absent.

    Returns (history, its directory, seconds spent simulating it now: 0 when read from the cache).
    The days run in a temporary sibling and are moved into place complete: a killed build leaves
    no half history behind. Processes that ask for the same history at once (the runs of a
    sweep) take turns on a lock file beside it: one simulates, the others then read it.
    ``workers``: processes for the days (:func:`day_workers`: one per core, at most one per day,
    one inside a sweep's worker). The day processes are spawned, so they import the main
    module: a script that calls this (or :func:`scenarios.app.prepare`) must do so under
    ``if __name__ == "__main__":``, or each day process runs the script again and waits on the
    lock its parent holds.
    """
    where = cache_root(cache_dir) / "history" / history_key(scenario, until)
    where.parent.mkdir(parents=True, exist_ok=True)
    with open(where.parent / f"{where.name}.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, also on a crash
        if (where / "history.json").is_file():
            return load_history(where), where, 0.0
        return _build_history(scenario, until, run_day, where, progress, day_workers(workers))


def day_workers(requested: int | None = None) -> int:
    """Processes for a history's days: ``requested`` (default one per core), but 1 inside a
    daemonic process (a sweep's pool worker or a dask worker), which may not start children;
    there the sweep's other workers already use the cores."""
    if multiprocessing.current_process().daemon:
        return 1
    return requested if requested is not None else (os.cpu_count() or 1)


def _build_history(scenario, until, run_day, where: Path, progress, workers: int):
    seeds = history_seeds(scenario.planning.history_days)
    progress(f"planning history: simulating {len(seeds)} ordinary day(s), seeds {seeds[0]}-{seeds[-1]}, "
             f"into {where} (once; cached)")
    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix=where.name + ".", dir=where.parent))
    try:
        history = simulate_history(scenario, seeds, tmp / "days", until, run_day, workers)
        save_history(history, tmp)
        shutil.rmtree(tmp / "days", ignore_errors=True)  # the days' outputs are not needed again
        shutil.rmtree(where, ignore_errors=True)  # an incomplete directory left by hand
        tmp.rename(where)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return history, where, time.perf_counter() - t0


def save_history(history: PlanningHistory, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    history.trips.to_parquet(out / "history_trips.parquet")
    (out / "history.json").write_text(json.dumps({"seeds": list(history.seeds),
                                                  "parked_power_w": history.parked_power_w}, indent=2))


def load_history(where: Path) -> PlanningHistory:
    """The history :func:`save_history` wrote into ``where``."""
    meta, trips = where / "history.json", where / "history_trips.parquet"
    if not meta.is_file() or not trips.is_file():
        raise InputError(f"planning history {where}: history.json or history_trips.parquet not found")
    m = json.loads(meta.read_text())
    return PlanningHistory(pd.read_parquet(trips), float(m["parked_power_w"]), tuple(m["seeds"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenarios.planning_history", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=None)
    ap.add_argument("--days", type=int, default=3)
    ap.add_argument("--until", default=None, metavar="HH:MM")
    ap.add_argument("--out", type=Path, default=Path("out/history"))
    args = ap.parse_args(argv)
    try:

        if args.scenario is not None and not args.scenario.is_file():
            raise InputError(f"--scenario: {args.scenario}: file not found")
        scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
        from scenarios.app import history_day  # app imports this module (a cycle)

        history = simulate_history(scenario, history_seeds(args.days), args.out, args.until, history_day,
                                   workers=day_workers())
        save_history(history, args.out)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{len(history.trips)} trips from seeds {list(history.seeds)}, parked draw "
          f"{history.parked_power_w / 1000:.1f} kW; written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
