"""A full service day with about 200 buses through the main job: wall time, phases, peak memory.

The network is the built-in Adlershof one: ``scenarios/full_day_cold.toml`` (05:00-24:00, the
three lines every 10 / 10 / 15 min, 150 kWh packs at -10 C, one terminal charger with two
150 kW plugs) with every headway divided by ``--frequency-scale`` (default 5: every 2 / 2 /
3 min, 1,518 trips). Why this network: its day is energy-tight by design, so the plan needs
many more buses than are driving at once (the plugs saturate and buses park once their
reserve is reached), and a five-fold timetable asks for about 225 buses; a 2-minute headway
on a city corridor is dense but real. No background traffic by default (``--traffic``): with
the base scenario's light traffic the five-fold timetable jams on Ernst-Ruska-Ufer, where
X1 and X3 queue behind cars before stop S08 (05:00-06:00 measured: 62 teleports, 41 of 78
trips served; with none: 0 teleports, all 78 served), and a day that does not run as planned
would measure the jam, not the co-simulation. The imported Helsinki extract (``docs/importer.md``) is
about 1 x 1.7 km with 8-10 min loops: its starter day needs 13 buses, and no feed day in the
extract comes near 200 without data this machine does not have.

The run is the main job's (:mod:`scenarios.app`): ``prepare`` (network, instance, static
plan), ``run_mode`` (the dispatched day in SUMO: plant, one OnlineECP per bus, trip records,
trace) and ``write_outputs`` into a staged output directory, the plan made on the ECP's
energies (``energy_source = "ecp"``; the planning history would add three such days). The
scenario's fleet is set to ``--max-fleet`` for planning only; the planned blocks then get exactly ``plan.fleet_size``
buses (plus the scenario's spare) in SUMO, so that the engine does not step buses that can
never leave. Prints JSON: network, trips, buses planned and used, the simulated span, SUMO's
step count and its own stepping time, the wall time of the whole run and of its phases
(network build, instance and plan, SUMO day, writing outputs), peak resident memory of the
process and of its finished children (``ru_maxrss``, MB), the size of the outputs and the
machine's load average before and after. After each mode's day, bare SUMO drives the same day
again (:func:`run_bare`: the same inputs, the same buses inserted at the same simulated times
on the same routes, the passengers' dwells the engine set and the buses it took out applied at
the same seconds, nothing read back; ``--route-dwells``: the route file's dwells instead, the
baseline before 25 Dec 2026), and ``ratio_to_bare_sumo`` is the SUMO day's wall time
over bare SUMO's, both from SUMO's start to its close, measured in the same run, beside the
mean number of vehicles each had in SUMO after a step (``--skip-bare`` leaves the replay out).

    python benchmarks/full_day.py [--frequency-scale 5] [--until HH:MM] [--mode static]
                                  [--max-fleet 400] [--out DIR] [--seed 1] [--traffic none]
                                  [--skip-bare] [--route-dwells] [--bare-subscribed]
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from a checkout

from benchmarks._bare_replay import SessionRecord, recording, replay_bare  # noqa: E402
from ebus.glossary import RunMode  # noqa: E402
from scenarios.app import Prepared, prepare, run_mode, write_outputs, _jsonable  # noqa: E402
from scenarios.cli import run_cli  # noqa: E402
from scenarios.config import Scenario, load_scenario, parse_hhmm  # noqa: E402
from scenarios.cosim.coupling import SumoSession  # noqa: E402
from scenarios.outputs import preflight_output_dir, staged_output  # noqa: E402
from sumo_nets.build import build_network  # noqa: E402

BASE_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "full_day_cold.toml"
MODES = (*(m.value for m in RunMode), "both")


def scaled_scenario(base: Scenario, frequency_scale: float, max_fleet: int, seed: int,
                    traffic: str) -> Scenario:
    """``base`` with every headway divided by ``frequency_scale`` and ``max_fleet`` buses to plan with."""
    data = base.to_dict()
    for line in data["lines"]:
        for band in line["headways"]:
            band["headway_s"] = band["headway_s"] / frequency_scale
    data["fleet"]["buses"] = max_fleet
    # planned on the ECP: the default planning history would first simulate three more such days,
    # and this benchmark measures one day of the co-simulation (as measured, before that default)
    data["planning"]["energy_source"] = "ecp"
    data["meta"].update(seed=seed, traffic=traffic, name=f"{base.meta.name}-x{frequency_scale:g}")
    return Scenario.from_dict(data, f"{base.source} x{frequency_scale:g}")


def fleet_as_planned(prep: Prepared) -> Prepared:
    """``prep`` with exactly the plan's buses (block k drives bus k; the spares are kept)."""
    fleet = dataclasses.replace(prep.instance.fleet, n_buses=prep.plan.fleet_size)
    return dataclasses.replace(prep, instance=dataclasses.replace(prep.instance, fleet=fleet))


@contextlib.contextmanager
def sumo_clock(record: list):
    """Append each SUMO session's (simulated time at close [s], its own stepping time [s])."""
    close = SumoSession.close

    def recording_close(session):
        if session.open:  # read before libsumo closes: the clock lives in SUMO
            record.append((session.time_s, session.sumo_wall_s))
        close(session)

    SumoSession.close = recording_close
    try:
        yield record
    finally:
        SumoSession.close = close


def run_bare(rec: SessionRecord, end_s: float, log_file: Path, *, replay_dwells: bool = True) -> dict:
    """Bare SUMO driving the co-simulation's day (:func:`benchmarks._bare_replay.replay_bare`:
    the same inputs, buses, passenger dwells and removals at the same seconds; with
    ``replay_dwells`` False the route file's dwells, the baseline before 25 Dec 2026). Wall
    time from SUMO's start to its close [s], beside the vehicles each carried."""
    r = replay_bare(rec, end_s, log_file=log_file, replay_dwells=replay_dwells)
    return {"bare_dwells": "the engine's, replayed" if replay_dwells else "the route file's",
            "bare_sumo_s": r["wall_s"], "bare_sumo_own_step_s": r["own_step_s"],
            "bare_sumo_steps": r["steps"], "bare_buses_inserted": r["buses_inserted"],
            "bare_dwells_replayed": r["dwells_replayed"], "bare_removals_replayed": r["removals_replayed"],
            "bare_replay_refused": r["refused"],
            "bare_steps_with_other_vehicle_count": r["steps_with_other_vehicle_count"],
            "bare_sumo_vehicles_mean": r["vehicles_mean"],
            "sumo_vehicles_mean": round(sum(rec.vehicles) / max(len(rec.vehicles), 1), 1)}


def peak_memory_mb() -> dict:
    """Peak resident set of this process and of its waited-for children [MB] (Linux: ru_maxrss in kB)."""
    self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    children_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {"self": round(self_kb / 1024.0, 1), "children": round(children_kb / 1024.0, 1)}


def tree_size_mb(root: Path) -> tuple[float, dict]:
    """Total size of the files under ``root`` [MB] and the largest ones by name [MB]."""
    sizes = {str(p.relative_to(root)): p.stat().st_size for p in root.rglob("*") if p.is_file()}
    largest = dict(sorted(sizes.items(), key=lambda kv: -kv[1])[:6])
    return round(sum(sizes.values()) / 1e6, 1), {k: round(v / 1e6, 2) for k, v in largest.items()}


def driving_counts(per_trip) -> tuple[int, float]:
    """Peak and time-weighted mean of the trips under way, from their actual departures and arrivals."""
    cols = ("actual_departure_s", "actual_arrival_s")
    if per_trip.empty or not all(c in per_trip.columns for c in cols):
        return 0, 0.0
    done = per_trip.dropna(subset=list(cols))
    if done.empty:
        return 0, 0.0
    events = sorted([(t, 1) for t in done[cols[0]]] + [(t, -1) for t in done[cols[1]]])
    level = peak = 0
    area = 0.0
    for (t, d), (t_next, _) in zip(events, events[1:] + [events[-1]]):
        level += d
        peak = max(peak, level)
        area += level * (t_next - t)
    span = events[-1][0] - events[0][0]
    return peak, round(area / span, 1) if span > 0 else 0.0


def bad_arguments(args) -> str:
    """The first problem with the command line, or "" (main prints it and exits 2)."""
    if not 0.1 <= args.frequency_scale <= 20.0:
        return f"--frequency-scale must be in [0.1, 20], got {args.frequency_scale:g}"
    if args.max_fleet < 1:
        return f"--max-fleet must be >= 1, got {args.max_fleet}"
    if args.until is not None:
        try:
            parse_hhmm(args.until)
        except ValueError as exc:
            return f"--until: {exc}"
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        return f"--out: {args.out}: exists and is not a directory"
    return ""


def _args(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frequency-scale", type=float, default=5.0,
                    help="divide every headway of full_day_cold.toml by this (default 5)")
    ap.add_argument("--until", default=None, metavar="HH:MM",
                    help="serve only the trips departing before this time (a slice of the day)")
    ap.add_argument("--mode", choices=MODES, default=RunMode.STATIC.value)
    ap.add_argument("--max-fleet", type=int, default=400, help="buses the planner may use")
    ap.add_argument("--out", type=Path, default=None,
                    help="keep the outputs here (default: a temporary directory, removed)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--traffic", default="none", help="background traffic level (default none)")
    ap.add_argument("--skip-bare", action="store_true",
                    help="leave out the bare-SUMO replay of each day (the baseline of ratio_to_bare_sumo)")
    ap.add_argument("--bare-subscribed", action="store_true",
                    help="also replay each day in bare SUMO with the co-simulation's subscriptions "
                         "(nothing read): how much of SUMO's own step inside the co-simulation they are")
    ap.add_argument("--route-dwells", action="store_true",
                    help="bare SUMO dwells the route file's stop durations, not the engine's (the "
                         "baseline before 25 Dec 2026)")
    return ap.parse_args(argv)


def run(args) -> dict:
    """The measured day (see the module docstring); returns the JSON report."""
    t_all = time.perf_counter()
    load_before = os.getloadavg()
    scenario = scaled_scenario(load_scenario(BASE_SCENARIO), args.frequency_scale, args.max_fleet,
                               args.seed, args.traffic)
    t0 = time.perf_counter()
    built = build_network(scenario.meta.network)  # prepare builds it again, from this cache
    network_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    prep = fleet_as_planned(prepare(scenario, args.until))
    prepare_s = time.perf_counter() - t0
    modes = (RunMode.STATIC.value, RunMode.DYNAMIC.value) if args.mode == "both" else (args.mode,)
    with contextlib.ExitStack() as stack:
        out = args.out or Path(stack.enter_context(tempfile.TemporaryDirectory())) / "out"
        preflight_output_dir(out, "--out")
        report = _run_day(prep, modes, out, args.until, not args.skip_bare, not args.route_dwells,
                          args.bare_subscribed)
        report["output_mb"], report["largest_outputs_mb"] = tree_size_mb(out)
    tt = prep.instance.timetable
    report = {
        "benchmark": "full_day", "network": built.name, "base_scenario": BASE_SCENARIO.name,
        "frequency_scale": args.frequency_scale, "until": args.until, "modes": list(modes),
        "seed": args.seed, "traffic": args.traffic, "trips": len(tt),
        "first_departure_h": round(tt.column("departure_s").min() / 3600.0, 3),
        "last_arrival_h": round(tt.column("arrival_s").max() / 3600.0, 3),
        "plan_method": prep.plan.method, "plan_status": prep.plan.status,
        "buses_planned": prep.plan.fleet_size, "spares": prep.instance.fleet.n_spares,
        "plan_lower_bound": dataclasses.asdict(prep.plan.lower_bound) if prep.plan.lower_bound else None,
        "network_build_s": round(network_s, 2), "prepare_s": round(prepare_s, 2),
        "plan_solve_s": round(prep.plan.solve_time_s, 2), **report,
        "wall_s": round(time.perf_counter() - t_all, 1), "peak_memory_mb": peak_memory_mb(),
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
    }
    return report


def _run_day(prep: Prepared, modes, out: Path, until: str | None, bare: bool = True,
             replay_dwells: bool = True, subscribed: bool = False) -> dict:
    """Run the modes' days in SUMO (each followed by its bare-SUMO replay with ``bare``) and write
    the main job's outputs into ``out``; the timings."""
    per_mode, results, clock, sessions = {}, [], [], []
    with staged_output(out) as stage, sumo_clock(clock), recording(sessions):
        for mode in modes:
            t0 = time.perf_counter()
            r = run_mode(mode, prep, stage / "work" / mode)
            day_s = time.perf_counter() - t0
            end_s, sumo_s = clock[-1]
            per_mode[mode] = _mode_report(r, day_s, sumo_s, end_s, prep)
            if bare:  # the day's own session is the last one opened; its route files are in the stage
                b = run_bare(sessions[-1], end_s, stage / "work" / mode / "bare_sumo.log",
                             replay_dwells=replay_dwells)
                b["ratio_to_bare_sumo"] = round(day_s / max(b["bare_sumo_s"], 1e-9), 3)
                b["bare_sumo_s"], b["bare_sumo_own_step_s"] = round(b["bare_sumo_s"], 2), round(b["bare_sumo_own_step_s"], 2)
                per_mode[mode].update(b)
                if subscribed:  # the ablation: the same replay, SUMO computing the subscriptions
                    sub = replay_bare(sessions[-1], end_s, log_file=stage / "work" / mode / "bare_sub.log",
                                      replay_dwells=replay_dwells, subscribe=True)
                    per_mode[mode].update(bare_subscribed_sumo_s=round(sub["wall_s"], 2),
                                          bare_subscribed_own_step_s=round(sub["own_step_s"], 2))
            results.append(r)
        t0 = time.perf_counter()
        record = {"scenario": prep.scenario.to_dict(), "seed": prep.wiring.day.seed, "until": until,
                  "plan": {"method": prep.plan.method, "fleet_size": prep.plan.fleet_size,
                           "status": prep.plan.status}, "planning_history": prep.history}
        write_outputs(stage, prep.wiring, record, [_jsonable(r.summary) for r in results], results)
        write_s = time.perf_counter() - t0
    return {"per_mode": per_mode, "write_outputs_s": round(write_s, 2)}


def _mode_report(r, day_s: float, sumo_s: float, end_s: float, prep: Prepared) -> dict:
    """One mode's numbers: span and steps (from the engine's setup), times, fleet and trips."""
    setup = prep.wiring.engine_setup(prep.built, prep.instance, Path("."))  # its begin_s
    peak, mean = driving_counts(r.per_trip)
    steps = round((end_s - setup.begin_s) / setup.step_length_s)
    s = r.summary
    return {"simulated_from_h": round(setup.begin_s / 3600.0, 3), "simulated_to_h": round(end_s / 3600.0, 3),
            "sumo_steps": steps, "sumo_day_s": round(day_s, 1), "sumo_own_step_s": round(sumo_s, 1),
            "per_step_ms": round(day_s / max(steps, 1) * 1e3, 2),
            "buses_used": s.get("buses_used"), "spares_used": s.get("spares_used"),
            "trips_served": s.get("trips_served"), "trips_cancelled": s.get("trips_cancelled"),
            "buses_driving_peak": peak, "buses_driving_mean": mean,
            "sumo_teleports": s.get("sumo_teleports"), "stranded_buses": s.get("stranded_buses")}


def main(argv=None) -> int:
    args = _args(argv)
    problem = bad_arguments(args)
    if problem:
        print(f"full_day: {problem}", file=sys.stderr)
        return 2

    def body() -> int:  # run_cli: an InputError met while running (--until before the first
        print(json.dumps(run(args), indent=2))  # departure, a full disk) is one line, exit 2
        return 0

    return run_cli(body)


if __name__ == "__main__":
    raise SystemExit(main())
