"""Cost of the co-simulation on top of SUMO, both measured in the same run.

The built-in Adlershof network in light traffic with N buses on its lines, departing every
``--headway-s`` (default: 60 s, or closer so that all N depart within the first 60 % of the
run; 24 buses over 40 min: 60 s). Run 1: the whole co-simulation (SUMO with subscriptions,
the plant for every bus, one OnlineECP per bus, trip records and the per-step trace); run 1b
the same without the trace
(``--skip-untraced`` leaves it out); run 2: bare SUMO driving run 1's day, stepped with nothing
read back: the same inputs, the same buses added at the same seconds, and the passenger dwells
the engine set applied at the same seconds (``benchmarks/_bare_replay.py``: bare SUMO then
carries the same vehicles, step for step, ``bare_replay``; ``--route-dwells``: the route file's
dwells, the baseline before 25 Dec 2026; ``--bare-subscribed`` also replays it with SUMO
computing the co-simulation's subscriptions, nothing read, and ``--bare-read`` with every step's
results read as the co-simulation reads them, no engine behind it); with ``--numpy-plant`` also run 1 with
the numpy fleet step the plant had before its compiled kernel
(``scenarios.plant.reference.NumpyPlant``, bit-equal results), the before/after of issue 15
part 1 in one run; with ``--per-bus-ecp`` also run 1 with every bus's ECP updated on its own
(``scenarios.cosim.engine.BATCHED_ECP = False``, the path before ``ecp.fleet.FleetECP``'s one
compiled call per step; the same bits); with ``--sections`` one more traced run whose engine parts are timed
separately (SUMO's own step, the reading of its results, the plant, the ECP updates, the trip
records, the trace, the rest of the engine's step and of the driving loop), in ms per step:
where the overhead sits (the timers add about 1 us per call, so that run is not the ratio's).
Before the timed runs a short untimed co-simulation (3 buses, 5 simulated minutes) loads the
compiled kernels of the plant and the ECP (numba's cache, or a compile on a fresh clone): a
one-time start-up cost like SUMO's, which the timed loops exclude (before 22 Dec 2026 the first
timed run paid it: 0.5 s for the ECP's first update alone, measured in a fresh process; the
later repeats of ``--repeat`` never did; ``--no-warmup`` measures that way). Prints JSON with the wall times (step
loops only, start-up excluded) and their ratios, all measured in the same run. The issue-15
goal is a ratio of at most 1.15 up to 24 buses and 1.3 beyond (200 buses). ``buses_driving_*``
counts the buses on a trip, ``buses_in_sumo_*`` those SUMO has inserted (only they cost an
ECP update per step): at 200 buses 7.2 s apart most wait at the terminal to be let in.

    python benchmarks/cosim_overhead.py [--buses 24|100|200] [--minutes 40] [--seed 1]
                                        [--headway-s S] [--repeat 1] [--skip-untraced]
                                        [--numpy-plant] [--per-bus-ecp] [--sections]
                                        [--no-warmup] [--route-dwells] [--bare-subscribed]
                                        [--bare-read]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._bare_replay import recording, replay_bare  # noqa: E402

TARGET_RATIO = 1.15
#: simulated seconds of the untimed warm-up run
WARMUP_S = 300.0
#: the goal beyond 24 buses (issue 15: at most 1.3x bare SUMO at 200 buses)
TARGET_RATIO_LARGE = 1.3


def target_ratio(n_buses: int) -> float:
    """The issue-15 goal for a fleet of ``n_buses``: 1.15 up to 24 buses, 1.3 beyond."""
    return TARGET_RATIO if n_buses <= 24 else TARGET_RATIO_LARGE


def default_headway_s(n_buses: int, minutes: float) -> float:
    """60 s, or closer so that all buses depart within the first 60 % of the run [s]."""
    return min(60.0, 0.6 * minutes * 60.0 / n_buses)


def departures(lines, n_buses, begin_s, headway_s):
    return [(begin_s + k * headway_s, lines[k % len(lines)]) for k in range(n_buses)]


def run_cosim(built, deps, begin_s, end_s, seed, work, trace_every_s, numpy_plant=False,
              per_bus_ecp=False):
    from scenarios.cosim import engine
    from scenarios.plant import Plant
    from scenarios.plant.reference import NumpyPlant

    setup = engine.EngineSetup(built, len(deps), seed, "light", begin_s, end_s, work,
                               trace_every_s=trace_every_s)
    engine.Plant = NumpyPlant if numpy_plant else Plant  # the engine builds its plant by this name
    engine.BATCHED_ECP = not per_bus_ecp
    try:
        return _run_engine(engine.Engine(setup), deps, end_s)
    finally:
        engine.Plant = Plant
        engine.BATCHED_ECP = True


#: (owner module, class, method, section) timed by --sections
SECTIONS = (("scenarios.cosim.engine", "Engine", "step", "engine_step"),
            ("scenarios.cosim.coupling", "SumoSession", "step", "sumo_step_and_read"),
            ("scenarios.plant", "Plant", "step", "plant"),
            ("ecp.online", "OnlineECP", "update", "ecp_updates"),  # --per-bus-ecp
            ("ecp.fleet", "FleetECP", "update", "ecp_updates"),  # all buses in one call
            ("scenarios.cosim.trips", "TripLog", "add_values", "trip_records"),
            ("scenarios.cosim.engine", "Engine", "_record", "trace"))


def run_sections(built, deps, begin_s, end_s, seed, work, per_bus_ecp=False) -> dict:
    """One traced co-simulation with the engine's parts timed: ms per step by part."""
    import importlib

    spent: dict[str, float] = {}
    saved = []

    def timed(cls, name, label):
        f = getattr(cls, name)
        saved.append((cls, name, f))

        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - t0
        setattr(cls, name, wrapper)

    for module, cls, name, label in SECTIONS:
        timed(getattr(importlib.import_module(module), cls), name, label)
    try:
        wall, steps, _, _, sumo_s = run_cosim(built, deps, begin_s, end_s, seed, work, 1.0,
                                              per_bus_ecp=per_bus_ecp)
    finally:
        for cls, name, f in saved:
            setattr(cls, name, f)
    ms = {k: v / steps * 1e3 for k, v in spent.items()}
    sumo_ms = sumo_s / steps * 1e3
    parts = {"sumo_step": sumo_ms, "sumo_read": ms["sumo_step_and_read"] - sumo_ms,
             "plant": ms.get("plant", 0.0), "ecp_updates": ms.get("ecp_updates", 0.0),
             "trip_records": ms.get("trip_records", 0.0), "trace": ms.get("trace", 0.0)}
    parts["engine_rest"] = ms["engine_step"] - sum(v for k, v in parts.items())
    parts["driving_loop_rest"] = wall / steps * 1e3 - ms["engine_step"]
    return {f"{k}_ms_per_step": round(v, 4) for k, v in parts.items()}


def _run_engine(eng, deps, end_s):
    with eng:
        k = 0
        active, inserted = [], []
        t0 = time.perf_counter()
        steps = 0
        while eng.time_s < end_s:
            while k < len(deps) and eng.time_s >= deps[k][0]:
                eng.start_trip(k, deps[k][1], f"t{k}")
                k += 1
            eng.step()
            logs = [log for log in map(eng.on_trip, range(len(deps))) if log is not None]
            active.append(len(logs))
            inserted.append(sum(log.departed_s is not None for log in logs))  # SUMO let it in
            steps += 1
        wall = time.perf_counter() - t0
        demand = eng.demand
        sumo_s = eng.sumo.sumo_wall_s
    counts = dict(buses_driving_peak=max(active), buses_driving_mean=round(sum(active) / len(active), 1),
                  buses_in_sumo_peak=max(inserted), buses_in_sumo_mean=round(sum(inserted) / len(inserted), 1))
    return wall, steps, counts, demand, sumo_s


def run_bare(built, deps, begin_s, end_s, seed, work, demand_file):
    """Bare SUMO with the same background traffic and bus departures, the route file's dwells
    (the baseline before 25 Dec 2026, ``--route-dwells``): step loop [s] and steps."""
    from scenarios.cosim.coupling import SumoSession, write_bus_vtype

    lines = {ln.line_id: ln for ln in built.lines}
    vtype = write_bus_vtype(work / "ebus.rou.xml")
    with SumoSession(built.net_file, [built.stops_file], [vtype, built.routes_file, demand_file],
                     step_length_s=1.0, begin_s=begin_s, end_s=end_s + 3600, seed=seed) as s:
        k = 0
        t0 = time.perf_counter()
        steps = 0
        while s.time_s < end_s:
            while k < len(deps) and s.time_s >= deps[k][0]:
                ln = lines[deps[k][1]]
                s.add_bus(f"t{k}", f"line_{ln.line_id}", depart_pos_m=ln.depart_pos_m,
                          arrival_pos_m=ln.arrival_pos_m, track=False)
                k += 1
            s.step_only()
            steps += 1
        return time.perf_counter() - t0, steps


def traced_run(built, deps, begin_s, end_s, seed, work):
    """The traced co-simulation (run 1), its SUMO session recorded for the bare replay."""
    sessions: list = []
    with recording(sessions):
        out = run_cosim(built, deps, begin_s, end_s, seed, work, 1.0)
    return (*out, sessions[-1])


def bad_arguments(args) -> str:
    """The first problem with the command line, or "" (main prints it and exits 2)."""
    if args.buses < 1:
        return f"--buses must be >= 1, got {args.buses}"
    if not 0.0 < args.minutes <= 24 * 60:
        return f"--minutes must be in (0, 1440], got {args.minutes:g}"
    if args.repeat < 1:
        return f"--repeat must be >= 1, got {args.repeat}"
    if args.headway_s is not None and not args.headway_s > 0.0:
        return f"--headway-s must be > 0, got {args.headway_s:g}"
    return ""


def main(argv=None) -> int:
    from sumo_nets.build import build_network

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--buses", type=int, default=24)
    ap.add_argument("--minutes", type=float, default=40.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--headway-s", type=float, default=None)
    ap.add_argument("--skip-untraced", action="store_true")
    ap.add_argument("--numpy-plant", action="store_true",
                    help="also run the co-simulation with the numpy plant step it had before")
    ap.add_argument("--no-warmup", action="store_true",
                    help="no untimed run first: the first timed run loads the compiled kernels")
    ap.add_argument("--sections", action="store_true",
                    help="also a traced run with the engine's parts timed (ms per step)")
    ap.add_argument("--bare-subscribed", action="store_true",
                    help="also replay the day in bare SUMO with the co-simulation's subscriptions "
                         "(nothing read): what of SUMO's slower own step inside the run they are")
    ap.add_argument("--bare-read", action="store_true",
                    help="also replay the day in bare SUMO reading every step's results as the "
                         "co-simulation does, with no engine behind it")
    ap.add_argument("--route-dwells", action="store_true",
                    help="bare SUMO dwells the route file's stop durations (the baseline before "
                         "25 Dec 2026), not the co-simulation's passenger dwells replayed")
    ap.add_argument("--per-bus-ecp", action="store_true",
                    help="also run the co-simulation with each bus's ECP updated on its own, "
                         "the path before the fleet's one compiled call (and its sections)")
    args = ap.parse_args(argv)
    problem = bad_arguments(args)
    if problem:
        print(f"cosim_overhead: {problem}", file=sys.stderr)
        return 2
    headway = args.headway_s or default_headway_s(args.buses, args.minutes)
    built = build_network("adlershof")
    begin = 7 * 3600.0
    end = begin + args.minutes * 60.0
    deps = departures(("X1", "X2", "X3"), args.buses, begin + 10.0, headway)
    runs = []
    sections = sections_pb = fidelity = None
    subscribed: list = []  # --bare-subscribed: (step loop [s], SUMO's own step [s]) per repeat
    bare_own: list = []  # the replay's own SUMO step [s] per repeat
    read: list = []  # --bare-read: (step loop [s], SUMO's own step [s]) per repeat
    with tempfile.TemporaryDirectory() as tmp:
        if not args.no_warmup:  # start-up, untimed: the kernels' first calls load or compile them
            run_cosim(built, deps[:3], begin, begin + WARMUP_S, args.seed, Path(tmp) / "warmup", 1.0)
        for r in range(max(args.repeat, 1)):
            work = Path(tmp) / f"r{r}"
            cosim, steps, counts, demand, sumo_in, session = traced_run(
                built, deps, begin, end, args.seed, work / "cosim")
            cosim_nt, sumo_in_nt = cosim, sumo_in
            if not args.skip_untraced:
                cosim_nt, _, _, _, sumo_in_nt = run_cosim(built, deps, begin, end, args.seed,
                                                           work / "cosim_nt", 0.0)
            cosim_np = sumo_in_np = float("nan")
            if args.numpy_plant:
                cosim_np, *_, sumo_in_np = run_cosim(built, deps, begin, end, args.seed,
                                                     work / "cosim_np", 1.0, numpy_plant=True)
            cosim_pb = sumo_in_pb = float("nan")
            if args.per_bus_ecp:
                cosim_pb, *_, sumo_in_pb = run_cosim(built, deps, begin, end, args.seed,
                                                     work / "cosim_pb", 1.0, per_bus_ecp=True)
            if args.sections and r == 0:
                sections = run_sections(built, deps, begin, end, args.seed, work / "cosim_sections")
                if args.per_bus_ecp:
                    sections_pb = run_sections(built, deps, begin, end, args.seed,
                                               work / "cosim_sections_pb", per_bus_ecp=True)
            if args.route_dwells:
                bare, _ = run_bare(built, deps, begin, end, args.seed, work, demand.file)
            else:  # the co-simulation's day: its dwells and removals replayed
                replay = replay_bare(session, end)
                bare = replay["loop_s"]
                bare_own.append(replay["own_step_s"])
                fidelity = {k: replay[k] for k in ("dwells_replayed", "refused",
                                                   "steps_with_other_vehicle_count")}
            if args.bare_subscribed:  # the ablation: the same replay, SUMO computing the subscriptions
                sub = replay_bare(session, end, replay_dwells=not args.route_dwells, subscribe=True)
                subscribed.append((sub["loop_s"], sub["own_step_s"]))
            if args.bare_read:  # the ablation: the replay reading SUMO as the co-simulation does
                rd = replay_bare(session, end, replay_dwells=not args.route_dwells, read=True)
                read.append((rd["loop_s"], rd["own_step_s"]))
            runs.append(dict(bare=bare, cosim_pb=cosim_pb, ratio_pb=cosim_pb / bare,
                             in_run_pb=cosim_pb / sumo_in_pb,
                             over_pb=(cosim_pb - sumo_in_pb) / steps * 1e3,
                             cosim_np=cosim_np, ratio_np=cosim_np / bare,
                             in_run_np=cosim_np / sumo_in_np, cosim=cosim, cosim_nt=cosim_nt, in_run=cosim / sumo_in,
                             in_run_nt=cosim_nt / sumo_in_nt, ratio=cosim / bare,
                             ratio_nt=cosim_nt / bare, sumo_in=sumo_in,
                             over=(cosim - sumo_in) / steps * 1e3,
                             over_bare=(cosim - bare) / steps * 1e3,
                             over_nt=(cosim_nt - sumo_in_nt) / steps * 1e3))
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}

    def untraced(value):  # None where --skip-untraced left the run out
        return None if args.skip_untraced else round(value, 3)

    out = {
        "benchmark": "cosim_overhead", "network": "adlershof", "traffic": "light",
        "background_trips": demand.n_trips, "buses": args.buses, "seed": args.seed,
        "headway_s": round(headway, 2), "untraced_run": not args.skip_untraced,
        "warmup_simulated_s": 0.0 if args.no_warmup else WARMUP_S,
        "simulated_s": args.minutes * 60.0, "steps": steps, "repeats": len(runs),
        **counts,  # on a trip (inserted or waiting to be), and inserted into SUMO
        "bare_dwells": "the route file's" if args.route_dwells else "the co-simulation's, replayed",
        "bare_replay": fidelity,  # of the last repeat: dwells replayed, refused, steps whose count differs
        "bare_sumo_s": round(med["bare"], 3), "cosim_s": round(med["cosim"], 3),
        "bare_sumo_own_step_s": round(statistics.median(bare_own), 3) if bare_own else None,
        "bare_subscribed_sumo_s": (round(statistics.median(x[0] for x in subscribed), 3)
                                   if subscribed else None),
        "bare_subscribed_own_step_s": (round(statistics.median(x[1] for x in subscribed), 3)
                                       if subscribed else None),
        "bare_read_sumo_s": round(statistics.median(x[0] for x in read), 3) if read else None,
        "bare_read_own_step_s": round(statistics.median(x[1] for x in read), 3) if read else None,
        "cosim_without_trace_s": untraced(med["cosim_nt"]),
        "sumo_step_in_cosim_s": round(med["sumo_in"], 3),
        "ratio": round(med["ratio"], 3), "ratio_without_trace": untraced(med["ratio_nt"]),
        "ratio_in_run": round(med["in_run"], 3),
        "ratio_in_run_without_trace": untraced(med["in_run_nt"]),
        "overhead_vs_bare_per_step_ms": round(med["over_bare"], 3),
        "overhead_in_run_per_step_ms": round(med["over"], 3),
        "overhead_in_run_per_step_without_trace_ms": untraced(med["over_nt"]),
        "numpy_plant_cosim_s": round(med["cosim_np"], 3) if args.numpy_plant else None,
        "numpy_plant_ratio": round(med["ratio_np"], 3) if args.numpy_plant else None,
        "numpy_plant_ratio_in_run": round(med["in_run_np"], 3) if args.numpy_plant else None,
        "per_bus_ecp_cosim_s": round(med["cosim_pb"], 3) if args.per_bus_ecp else None,
        "per_bus_ecp_ratio": round(med["ratio_pb"], 3) if args.per_bus_ecp else None,
        "per_bus_ecp_ratio_in_run": round(med["in_run_pb"], 3) if args.per_bus_ecp else None,
        "per_bus_ecp_overhead_in_run_per_step_ms": (round(med["over_pb"], 3)
                                                    if args.per_bus_ecp else None),
        "sections": sections,  # --sections: ms per step by part, from its own timed run
        "sections_per_bus_ecp": sections_pb,  # --sections --per-bus-ecp: the same, per-bus ECP
        "target_ratio": target_ratio(args.buses),
        "meets_target": med["ratio"] <= target_ratio(args.buses),
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
