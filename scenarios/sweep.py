"""Scenario sweeps: a grid of scenario overrides x seeds, each point one resumable run.

    python -m scenarios.sweep FILE [--out DIR] [--workers N] [--scheduler tcp://HOST:PORT]
    python -m scenarios.sweep FILE --trace RUN_ID [--out DIR]   # one run, every output kept

A sweep file (TOML) names a base scenario, a grid of overrides and the seeds::

    [sweep]
    name = "example"
    base = "default"                 # or a scenario file, relative to this sweep file
    seeds = [1, 2, 3]
    modes = ["static", "dynamic"]    # both modes run inside each run: same plan, same seed
    until = "07:30"                  # optional: serve only the trips departing before this
    # policy = "dynamic_no_margin"   # optional, one-mode files: its name in the fleet search

    [grid]                           # every combination of these values is one grid point
    traffic = ["light", "heavy"]
    "fleet.buses" = [9, 10]

    [set]                            # optional: overrides applied to every run
    "outputs.trace_every_s" = 10.0

Grid and ``[set]`` keys are the override keys of :meth:`scenarios.config.Scenario.replace`
(``traffic``, ``"fleet.buses"``, ``"fleet.battery_kwh"``, ``"planning.safety_margin"``,
``prediction_mode``, ...) plus ``"chargers.<key>"`` (``power_kw``, ``points``, ...), which
sets that key on every charger. Each grid point x seed is one run whose id is a readable slug
of its overrides and a hash of everything that determines its result (resolved scenario,
``until``, modes), so a changed base scenario never reuses stale results.

Runs go to a dask.distributed cluster: by default a ``LocalCluster`` of ``--workers``
single-threaded worker processes (spawned; one SUMO per process), with ``--scheduler`` an
existing cluster. Results are written by this process as each run finishes, atomically:
``runs/<run_id>.parquet`` (the run's trip rows; its summary rows, resolved scenario, seed and
overrides in the file's metadata, see :func:`read_run`). A re-run skips the finished runs; a
failed run writes ``failures/<run_id>.json`` and the others go on. At the end ``summary.csv`` /
``summary.parquet`` (one row per run and mode) and ``trips.parquet`` collect every finished run.
A run file is trusted only when its Parquet footer and run record read back (see
:func:`run_file_problem`); a truncated or foreign file is reported, ignored by the readers
and re-run by a restarted sweep. ``sweep.json`` and every result file are written atomically
(:mod:`scenarios.outputs`), so a crash or a full disk never leaves a half-written file and a
run that finished is kept whatever happens to the runs after it.

Exit status (:mod:`scenarios.cli`): 0 all runs finished, 2 bad input or an output location
that cannot take the results (one line on stderr), 3 some runs failed (the others finished),
1 a bug (traceback).
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import math
import os
import re
import sys
import tempfile
import threading
import time
import tomllib
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ecp.errors import InputError
from scenarios.cli import EXIT_OK, EXIT_RUNS_FAILED, HelpFormatter, Progress, run_cli
from scenarios.outputs import (OutputError, atomic_write, atomic_write_json, is_output_oserror,
                               preflight_output_dir)

__all__ = ["RunSpec", "Sweep", "apply_overrides", "load_sweep", "read_results", "read_run",
           "run_file_problem", "run_sweep", "main"]

MODES = ("static", "dynamic")
META_KEY = b"ebus.run"  # Parquet file metadata key holding a run's JSON record
_SWEEP_KEYS = ("name", "base", "seeds", "modes", "until", "policy")
_RESERVED = ("seed", "scenario.seed", "meta.seed")  # the seed is an axis of its own: [sweep] seeds
#: a sweep name is one directory under the output root: no separators, no "..", no leading dot
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
SWEEPS_ROOT = Path("out/sweeps")


# ------------------------------------------------------------------------------ sweep files
@dataclass(frozen=True)
class RunSpec:
    """One run: a grid point x seed, resolved into a scenario (``to_dict`` form, SI)."""

    run_id: str
    point: tuple[tuple[str, Any], ...]   # the grid point's (key, value) pairs, file units
    seed: int
    scenario: dict                       # resolved scenario (Scenario.to_dict)
    until: str | None
    modes: tuple[str, ...]

    @property
    def overrides(self) -> dict[str, Any]:
        return {**dict(self.point), "seed": self.seed}


@dataclass(frozen=True)
class Sweep:
    """A parsed, validated sweep file; :attr:`runs` lists every grid point x seed."""

    name: str
    source: str
    base: str
    seeds: tuple[int, ...]
    modes: tuple[str, ...]
    until: str | None
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    fixed: tuple[tuple[str, Any], ...]
    runs: tuple[RunSpec, ...]
    #: the name a one-mode file's policy goes by in the fleet search's tables (an ablation of the
    #: dispatcher next to the policy it varies); None: the mode's own name
    policy: str | None = None

    @property
    def axes(self) -> tuple[str, ...]:
        return tuple(k for k, _ in self.grid)


def _strip_source(msg: str, scenario) -> str:
    prefix = f"{scenario.source}: "
    return msg[len(prefix):] if msg.startswith(prefix) else msg


def apply_overrides(scenario, overrides: dict[str, Any]):
    """``scenario`` with ``overrides`` applied and re-validated (raises InputError).

    ``"chargers.<file key>"`` sets that key on every charger (Scenario.replace has no syntax
    for arrays of tables); every other key goes to :meth:`Scenario.replace`.
    """
    from scenarios.config import ChargerConfig, Scenario

    charger = {k.split(".", 1)[1]: v for k, v in overrides.items() if k.startswith("chargers.")}
    rest = {k: v for k, v in overrides.items() if not k.startswith("chargers.")}
    if charger:
        if not scenario.chargers:
            raise InputError(f"{next(iter(charger))}: the scenario has no chargers")
        by_key = {(f.metadata["rule"].key or f.name) if "rule" in f.metadata else f.name: f
                  for f in dataclasses.fields(ChargerConfig)}
        data = scenario.to_dict()
        for key, value in charger.items():
            f = by_key.get(key)
            if f is None:
                raise InputError(f"chargers.{key}: unknown key {key!r} (known: {', '.join(by_key)})")
            scale = f.metadata["rule"].scale if "rule" in f.metadata else 1.0
            if scale != 1.0 and isinstance(value, (int, float)) and not isinstance(value, bool):
                value = value * scale
            for c in data["chargers"]:
                c[f.name] = value
        scenario = Scenario.from_dict(data, scenario.source)
    return scenario.replace(**rest) if rest else scenario


def _slug(point: tuple[tuple[str, Any], ...], seed: int) -> str:
    parts = [f"{k.rsplit('.', 1)[-1]}-{v}" for k, v in point] + [f"s{seed}"]
    text = "_".join(parts)
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "-" for ch in text)
    return safe[:80]


def run_id_of(scenario_dict: dict, until: str | None, modes: tuple[str, ...],
              point: tuple[tuple[str, Any], ...], seed: int) -> str:
    """Readable slug of the overrides + a hash of everything that determines the result."""
    key = json.dumps({"scenario": scenario_dict, "until": until, "modes": list(modes)},
                     sort_keys=True, default=str)
    return f"{_slug(point, seed)}-{hashlib.sha256(key.encode()).hexdigest()[:10]}"


def _scalar(v: Any) -> bool:
    return isinstance(v, (str, int, float, bool)) and not (isinstance(v, float) and not math.isfinite(v))


def load_sweep(path: str | Path) -> Sweep:
    """Parse and validate a sweep file; every problem is a one-line InputError naming it."""
    path = Path(path)
    src = path.name
    doc = _read_sweep_toml(path)
    name, seeds, modes, until, until_s, base, policy = _parse_sweep_table(src, doc["sweep"])
    scenario = _base_scenario(src, path, base)
    fixed = _value_items(src, doc, "set")
    grid = _value_items(src, doc, "grid")
    _check_grid(src, grid, fixed)
    runs = _expand_runs(src, scenario, grid, fixed, seeds, modes, until, until_s)
    return Sweep(name, src, base, tuple(seeds), tuple(modes), until,
                 tuple((k, tuple(v)) for k, v in grid), tuple(fixed), tuple(runs), policy)


def _read_sweep_toml(path: Path) -> dict:
    """The file's tables, checked for their names and kinds."""
    src = path.name
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read sweep file ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{src}: not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise InputError(f"{src}: not a UTF-8 text file") from None
    unknown = [k for k in doc if k not in ("sweep", "grid", "set")]
    if unknown:
        raise InputError(f"{src}: unknown table {unknown[0]!r} (known: sweep, grid, set)")
    for table in ("sweep", "grid", "set"):
        if table in doc and not isinstance(doc[table], dict):
            raise InputError(f"{src}: [{table}] expected a table, got {doc[table]!r}")
    if "sweep" not in doc:
        raise InputError(f"{src}: missing table [sweep]")
    return doc


def _parse_sweep_table(src: str, sw: dict):
    """``[sweep]``: (name, seeds, modes, until, until_s, base, policy), each checked."""
    from scenarios.config import parse_hhmm

    unknown = [k for k in sw if k not in _SWEEP_KEYS]
    if unknown:
        raise InputError(f"{src}: [sweep] unknown key {unknown[0]!r} (known: {', '.join(_SWEEP_KEYS)})")
    for key in ("name", "seeds"):
        if key not in sw:
            raise InputError(f"{src}: [sweep] missing key {key!r}")
    name = sw["name"]
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{src}: [sweep] name: expected a non-empty string, got {name!r}")
    if not _NAME.fullmatch(name.strip()) or ".." in name:
        raise InputError(f"{src}: [sweep] name: expected a plain directory name (letters, digits, "
                         f"'.', '_', '-'; no '/', no '..', at most 100 characters), got {name!r}")
    seeds = sw["seeds"]
    if (not isinstance(seeds, list) or not seeds
            or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in seeds)):
        raise InputError(f"{src}: [sweep] seeds: expected a non-empty array of integers >= 0, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise InputError(f"{src}: [sweep] seeds: duplicate seed in {seeds!r}")
    modes = sw.get("modes", list(MODES))
    if (not isinstance(modes, list) or not modes or any(m not in MODES for m in modes)
            or len(set(modes)) != len(modes)):
        raise InputError(f"{src}: [sweep] modes: expected a non-empty array of distinct "
                         f"{' / '.join(repr(m) for m in MODES)}, got {modes!r}")
    until, until_s = sw.get("until"), None
    if until is not None:
        try:
            until_s = parse_hhmm(until)
        except ValueError as exc:
            raise InputError(f"{src}: [sweep] until: {exc}") from None
    base = sw.get("base", "default")
    if not isinstance(base, str) or not base:
        raise InputError(f"{src}: [sweep] base: expected \"default\" or a scenario file, got {base!r}")
    policy = sw.get("policy")
    if policy is not None:
        if not isinstance(policy, str) or not _NAME.fullmatch(policy):
            raise InputError(f"{src}: [sweep] policy: expected a plain name (letters, digits, '.', '_', "
                             f"'-'), got {policy!r}")
        if len(modes) != 1:
            raise InputError(f"{src}: [sweep] policy: names the policy of a one-mode file, "
                             f"this one has modes {modes!r}")
    return name.strip(), seeds, modes, until, until_s, base, policy


def _base_scenario(src: str, path: Path, base: str):
    """The scenario every run starts from: the built-in default or a file next to the sweep."""
    from scenarios.config import default_scenario, load_scenario

    if base == "default":
        return default_scenario()
    base_path = (path.parent / base).resolve()
    if not base_path.is_file():
        raise InputError(f"{src}: [sweep] base: scenario file {base!r} not found (looked in {path.parent})")
    try:
        return load_scenario(base_path)
    except InputError as exc:
        raise InputError(f"{src}: [sweep] base: {exc}") from None


def _value_items(src: str, doc: dict, table: str) -> list[tuple[str, Any]]:
    """The (dotted key, value) pairs of ``[set]`` or ``[grid]``; no seed, no sub-tables."""
    items = list(doc.get(table, {}).items())
    for key, value in items:
        if key in _RESERVED:
            raise InputError(f"{src}: [{table}] {key}: the seed is not a grid key; use [sweep] seeds")
        if isinstance(value, dict):
            raise InputError(f"{src}: [{table}] {key}: expected a value, got a table "
                             f"(write dotted keys in quotes: \"fleet.buses\" = ...)")
    return items


def _check_grid(src: str, grid: list, fixed: list) -> None:
    if not grid:
        raise InputError(f"{src}: [grid] needs at least one key (a list of values to sweep)")
    clash = [k for k, _ in grid if k in dict(fixed)]
    if clash:
        raise InputError(f"{src}: [grid] {clash[0]}: also set in [set]")
    for key, values in grid:
        if not isinstance(values, list) or not values or not all(_scalar(v) for v in values):
            raise InputError(f"{src}: [grid] {key}: expected a non-empty array of values, got {values!r}")
        if len({json.dumps(v) for v in values}) != len(values):
            raise InputError(f"{src}: [grid] {key}: duplicate value in {values!r}")


def _expand_runs(src: str, scenario, grid: list, fixed: list, seeds: list, modes: list,
                 until, until_s) -> list[RunSpec]:
    """Grid x seeds runs, each resolved to its full scenario; every override is checked alone
    first, so a message names the offending value."""
    def resolve(table: str, overrides: dict[str, Any], what: str):
        try:
            return apply_overrides(scenario, overrides)
        except InputError as exc:
            raise InputError(f"{src}: [{table}] {what}: {_strip_source(str(exc), scenario)}") from None

    if fixed:
        resolve("set", dict(fixed), ", ".join(k for k, _ in fixed))
    for key, values in grid:
        for v in values:
            resolve("grid", {**dict(fixed), key: v}, f"{key} = {v!r}")
    runs = []
    for combo in itertools.product(*[values for _, values in grid]):
        point = tuple(zip([k for k, _ in grid], combo))
        for seed in seeds:
            sc = resolve("grid", {**dict(fixed), **dict(point), "seed": seed},
                         ", ".join(f"{k} = {v!r}" for k, v in point))
            sc = sc.replace(**{"outputs.plots": False})  # per-run plots are discarded anyway
            if until is not None:
                _check_until(src, until, until_s, sc)
            d = sc.to_dict()
            runs.append(RunSpec(run_id_of(d, until, tuple(modes), point, seed), point, seed, d,
                                until, tuple(modes)))
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):  # e.g. two grid values that resolve to the same scenario
        dup = next(i for i in ids if ids.count(i) > 1)
        raise InputError(f"{src}: [grid] two grid points resolve to the same run ({dup})")
    return runs


def _check_until(src: str, until: str, until_s: float, scenario) -> None:
    """``until`` must leave at least one departure: the earliest headway band starts one."""
    from scenarios.config import format_hhmm

    first = min(h.start_s for ln in scenario.lines for h in ln.headways)
    if until_s <= first:
        raise InputError(f"{src}: [sweep] until: {until} is not after the first departure "
                         f"({format_hhmm(first)}); no trip would run")


# ------------------------------------------------------------------------------- one run
_SUMO_LOCK = threading.Lock()  # libsumo holds one simulation per process


def execute_run(spec: RunSpec) -> dict:
    """Run one RunSpec (in a worker process); never raises for a failing scenario.

    Returns ``{"ok": True, "summaries": [...], "trips": DataFrame, "plan": {...}}`` or
    ``{"ok": False, "error": one line, "traceback": text}``. The scenario's own files go to a
    scratch directory that is removed afterwards: only the returned data is kept.
    """
    import shutil

    t0 = time.perf_counter()
    with _SUMO_LOCK:
        scratch = Path(tempfile.mkdtemp(prefix=f"sweep-{spec.run_id[:40]}-"))
        try:
            from scenarios.config import Scenario
            from scenarios.app import run_scenario

            scenario = Scenario.from_dict(spec.scenario, f"run {spec.run_id}")
            summaries, trips, _, plan = run_scenario(scenario, scratch, spec.modes, spec.until)
            return {"ok": True, "summaries": summaries, "trips": trips,
                    "plan": {"method": plan.method, "fleet_size": plan.fleet_size,
                             "status": str(plan.status)},
                    "wall_s": time.perf_counter() - t0, "host": os.uname().nodename}
        except Exception as exc:  # recorded by the caller; a failed run never stops the others
            return {"ok": False, "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
                    "traceback": traceback.format_exc(), "wall_s": time.perf_counter() - t0,
                    "host": os.uname().nodename}
        finally:
            shutil.rmtree(scratch, ignore_errors=True)


# ------------------------------------------------------------------------------- results
def _record(sweep: Sweep, spec: RunSpec, result: dict) -> dict:
    return {"sweep": sweep.name, "run_id": spec.run_id, "point": [list(p) for p in spec.point],
            "axes": list(sweep.axes), "seed": spec.seed, "until": spec.until,
            "modes": list(spec.modes), "scenario": spec.scenario, "plan": result.get("plan"),
            "summaries": result.get("summaries"), "wall_s": round(result["wall_s"], 2),
            "host": result.get("host")}


def write_run(out: Path, sweep: Sweep, spec: RunSpec, result: dict) -> Path:
    """``runs/<run_id>.parquet``: trip rows + the run record (JSON) in the file metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    trips = result["trips"].copy()
    trips.insert(0, "run_id", spec.run_id)
    table = pa.Table.from_pandas(trips, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[META_KEY] = json.dumps(_record(sweep, spec, result), default=str).encode()
    table = table.replace_schema_metadata(meta)
    path = out / "runs" / f"{spec.run_id}.parquet"
    atomic_write(path, lambda tmp: pq.write_table(table, tmp))
    return path


def write_failure(out: Path, sweep: Sweep, spec: RunSpec, error: str, detail: str, wall_s: float) -> Path:
    rec = {**_record(sweep, spec, {"wall_s": wall_s}), "error": error, "traceback": detail}
    path = out / "failures" / f"{spec.run_id}.json"
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(rec, indent=2, default=str)))
    return path


def read_run(path: Path) -> tuple[dict, pd.DataFrame]:
    """A run file -> (its record: run_id, point, seed, scenario, summaries, ...; its trips)."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    rec = json.loads(table.schema.metadata[META_KEY])
    return rec, table.to_pandas()


def run_file_problem(path: Path) -> str | None:
    """Why ``runs/<run_id>.parquet`` cannot be trusted (truncated, no run record, another
    run's record), or None when its footer and record read back."""
    import pyarrow.parquet as pq

    try:
        meta = pq.ParquetFile(path).schema_arrow.metadata or {}
        rec = json.loads(meta[META_KEY])
        if rec.get("run_id") != Path(path).stem or not isinstance(rec.get("summaries"), list):
            return "its run record names another run or has no summaries"
    except KeyError:
        return "no run record in its metadata"
    except Exception as exc:  # ArrowInvalid, OSError, JSONDecodeError: whatever the damage is
        return f"unreadable ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
    return None


def trusted_runs(directory: Path):
    """Every finished run of a sweep directory as ``(path, record, trips)``, in file order, for
    tools that read a sweep's days; a missing directory, one without runs or a run file that
    cannot be trusted (:func:`run_file_problem`) is bad input (:class:`InputError`)."""
    d = Path(directory)
    if not d.is_dir():
        raise InputError(f"{d}: not a directory")
    paths = sorted((d / "runs").glob("*.parquet"))
    if not paths:
        raise InputError(f"{d}: no finished runs (expected a sweep directory with runs/*.parquet)")
    for path in paths:
        why = run_file_problem(path)
        if why is not None:
            raise InputError(f"{path}: {why}")
        rec, trips = read_run(path)
        yield path, rec, trips


def _run_files(out: Path) -> tuple[list[Path], list[tuple[Path, str]]]:
    ok, ignored = [], []
    for path in sorted((Path(out) / "runs").glob("*.parquet")):
        why = run_file_problem(path)
        (ok.append(path) if why is None else ignored.append((path, why)))
    return ok, ignored


def read_results(out: Path, ignored: list | None = None) -> tuple[pd.DataFrame, pd.DataFrame, list[dict]]:
    """All finished runs of a sweep directory.

    Returns (summary: one row per run and mode, with a column per grid axis, ``seed`` and
    ``run_id``; trips: every trip row with ``run_id``; failures: the failure records). Run
    files that cannot be trusted (:func:`run_file_problem`) and unreadable failure records
    are skipped; pass a list as ``ignored`` to receive ``(path, reason)`` for each.
    """
    rows, trips = [], []
    good, bad = _run_files(out)
    if ignored is not None:
        ignored.extend(bad)
    for path in good:
        rec, t = read_run(path)
        point = {k: v for k, v in rec["point"]}
        for s in rec["summaries"]:
            rows.append({"run_id": rec["run_id"], **point, **s, "seed": rec["seed"],
                         "fleet_buses": rec["scenario"]["fleet"]["buses"],
                         "fleet_spares": rec["scenario"]["fleet"]["spares"],
                         "run_wall_s": rec["wall_s"]})
        trips.append(t)
    failures = []
    for p in sorted((Path(out) / "failures").glob("*.json")):
        try:
            failures.append(json.loads(p.read_text()))
        except (OSError, ValueError) as exc:
            if ignored is not None:
                ignored.append((p, f"unreadable failure record ({type(exc).__name__})"))
    summary = pd.DataFrame(rows)
    return summary, (pd.concat(trips, ignore_index=True) if trips else pd.DataFrame()), failures


# ------------------------------------------------------------------------------- the sweep
def _client(scheduler: str | None, workers: int):
    """A dask client: on ``scheduler``, or on a fresh LocalCluster of single-threaded processes."""
    import dask
    import distributed

    if scheduler is not None:
        try:
            return distributed.Client(scheduler, timeout="15s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler: cannot connect to {scheduler!r} ({exc})") from None
    # a run that kills its worker (libsumo can segfault) fails once instead of being retried
    # spawned (not forked) workers: libsumo's state must never be copied into a child
    dask.config.set({"distributed.scheduler.allowed-failures": 0,
                     "distributed.worker.multiprocessing-method": "spawn"})
    # CRITICAL only: a failed run is recorded from its future (failures/*.json) with its one-line
    # error; what dask logs at ERROR besides is teardown noise (a worker's heartbeat racing the
    # scheduler's close printed a traceback after a finished sweep, round 24)
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", memory_limit=0,
                                       silence_logs=50)
    return distributed.Client(cluster), cluster


def run_sweep(sweep: Sweep, out: Path, workers: int = 1, scheduler: str | None = None,
              progress: bool | None = None, every_s: float = 30.0) -> dict:
    """Run every unfinished run of ``sweep`` into ``out``; returns counts.

    Result files are written here (not on the workers), so a remote cluster needs no shared
    file system, only the project importable on its workers. A run file that cannot be
    trusted is re-run. ``progress``: a bar (True), one line every ``every_s`` (False), or
    whichever fits stderr (None). A full disk raises :class:`OutputError`; the runs written
    before it are kept.
    """
    import distributed

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "sweep.json",
        {"name": sweep.name, "source": sweep.source, "base": sweep.base, "seeds": list(sweep.seeds),
         "modes": list(sweep.modes), "until": sweep.until,
         "grid": {k: list(v) for k, v in sweep.grid}, "set": dict(sweep.fixed),
         "runs": [r.run_id for r in sweep.runs]})
    good, bad = _run_files(out)
    for path, why in bad:
        print(f"runs/{path.name}: ignored and run again: {why}", file=sys.stderr)
    done = {p.stem for p in good}
    todo = [r for r in sweep.runs if r.run_id not in done]
    counts = {"runs": len(sweep.runs), "skipped": len(sweep.runs) - len(todo), "finished": 0, "failed": 0}
    if not todo:
        _collect(out)
        return counts
    client, cluster = _client(scheduler, min(workers, len(todo)))
    try:
        futures = {client.submit(execute_run, r, key=f"run-{r.run_id}", pure=False): r for r in todo}
        with Progress(len(todo), f"sweep {sweep.name}", "run", every_s, tty=progress) as bar:
            for fut in distributed.as_completed(futures):
                _take(out, sweep, futures[fut], fut, counts, bar)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    _collect(out)
    return counts


def _take(out: Path, sweep: Sweep, spec: RunSpec, fut, counts: dict, bar: Progress) -> None:
    """Write one finished future's run file (or its failure record) and count it."""
    try:
        res = fut.result()
    except Exception as exc:  # the worker died (KilledWorker) or could not unpickle
        res = {"ok": False, "error": f"{type(exc).__name__}: {exc}".splitlines()[0],
               "traceback": traceback.format_exc(), "wall_s": float("nan")}
    try:
        if res["ok"]:
            write_run(out, sweep, spec, res)
            (out / "failures" / f"{spec.run_id}.json").unlink(missing_ok=True)
            counts["finished"] += 1
        else:
            write_failure(out, sweep, spec, res["error"], res["traceback"], res["wall_s"])
            counts["failed"] += 1
            bar.write(f"run {spec.run_id} failed: {res['error']}")
    except OSError as exc:
        if not is_output_oserror(exc):
            raise
        raise OutputError(f"{out}: cannot write run {spec.run_id} ({exc.strerror or exc}); the "
                          f"{counts['skipped'] + counts['finished']} finished run(s) on disk are kept, run the sweep "
                          f"again when there is space") from exc
    bar.update(1, failed=0 if res["ok"] else 1)


def _collect(out: Path) -> None:
    summary, trips, _ = read_results(out)
    if summary.empty:
        return
    atomic_write(out / "summary.parquet", lambda tmp: summary.to_parquet(tmp))
    atomic_write(out / "summary.csv", lambda tmp: summary.to_csv(tmp, index=False))
    atomic_write(out / "trips.parquet", lambda tmp: trips.to_parquet(tmp))


def add_cluster_arguments(ap: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--scheduler``, as every command that runs SUMO days on dask has them."""
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="local worker processes, one SUMO each (ignored with --scheduler; default: the "
                         "number of CPUs, here %(default)s)")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="submit to this dask.distributed scheduler instead of a local cluster")


def check_cluster_arguments(args: argparse.Namespace) -> None:
    """One-line InputError for a bad ``--workers`` or ``--scheduler``."""
    if args.workers < 1:
        raise InputError(f"--workers: expected an integer >= 1, got {args.workers}")
    if args.scheduler is not None and "://" not in args.scheduler:
        raise InputError(f"--scheduler: expected an address like tcp://HOST:PORT, got {args.scheduler!r}")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m scenarios.sweep", description=__doc__.splitlines()[0],
                                 formatter_class=HelpFormatter,
                                 epilog="exit status: 0 all runs finished, 2 bad input or output "
                                        "location, 3 some runs failed, 1 a bug")
    ap.add_argument("file", type=Path, help="sweep file (TOML)")
    ap.add_argument("--out", type=Path, default=None,
                    help=f"results directory (default: {SWEEPS_ROOT}/<[sweep] name>)")
    add_cluster_arguments(ap)
    ap.add_argument("--progress-every-s", type=float, default=30.0,
                    help="without a terminal: seconds between one-line progress reports")
    ap.add_argument("--trace", default=None, metavar="RUN_ID",
                    help="run only this run of the file (its run_id, as in summary.csv) and keep every "
                         "output of the main job (decisions, SOC, charging, trips) in --out "
                         f"(default: {SWEEPS_ROOT}/<[sweep] name>_trace/RUN_ID), replaced atomically")
    return ap


def trace_run(sweep: Sweep, run_id: str, out: Path) -> list[dict]:
    """One run of a sweep with every output of the main job (:func:`scenarios.app.run_scenario`):
    to see why a run of a study did what it did. Returns its summaries."""
    from scenarios.app import run_scenario  # noqa: PLC0415
    from scenarios.config import Scenario  # noqa: PLC0415

    spec = next((r for r in sweep.runs if r.run_id == run_id), None)
    if spec is None:
        raise InputError(f"--trace: no run {run_id!r} in {sweep.source} (its run ids are the file's "
                         f"grid x seeds, as in summary.csv: {sweep.runs[0].run_id}, ...)")
    scenario = Scenario.from_dict(spec.scenario, f"run {spec.run_id}")
    return run_scenario(scenario, out, spec.modes, spec.until)[0]


def main(argv=None) -> int:
    args = _parser().parse_args(argv)

    def body() -> int:
        check_cluster_arguments(args)
        if not args.progress_every_s > 0:
            raise InputError(f"--progress-every-s: expected a number > 0, got {args.progress_every_s}")
        sweep = load_sweep(args.file)
        if args.trace is not None:
            out = args.out or SWEEPS_ROOT / f"{sweep.name}_trace" / args.trace
            summaries = trace_run(sweep, args.trace, out)
            print(json.dumps({"out": str(out), "summaries": summaries}, default=str))
            return EXIT_OK
        out = args.out or SWEEPS_ROOT / sweep.name
        preflight_output_dir(out, "--out", require_replaceable=False)
        t0 = time.perf_counter()
        counts = run_sweep(sweep, out, args.workers, args.scheduler, every_s=args.progress_every_s)
        counts.update(out=str(out), wall_s=round(time.perf_counter() - t0, 1))
        print(json.dumps(counts))
        if counts["failed"]:
            print(f"{counts['failed']} run(s) failed; see {out / 'failures'}", file=sys.stderr)
            return EXIT_RUNS_FAILED
        return EXIT_OK

    return run_cli(body)


if __name__ == "__main__":
    # run as scenarios.sweep, not __main__, so workers unpickle RunSpec/execute_run by name
    from scenarios.sweep import main as _main

    raise SystemExit(_main())
