"""The fleet-size search of the fair comparison on a scenario's own day, by pure replay.

    python -m scenarios.fair_replay [--scenario FILE] [--until HH:MM] [--seeds N] [--traffic ...] [--out DIR]

The scenario's instance and static plan (:func:`scenarios.app.prepare`, so the same planned
energies, parked-bus rule and plan as a SUMO run of it) replayed by
:func:`scheduler.fair_study.run_study`: planned values x seeded traffic factors
(:mod:`scheduler.traffic`: ``free``, ``normal``, ``heavy``), not SUMO. For each policy, traffic
level and seed, the fleet grows from the plan's overlap and energy bounds until a day has no cancelled and no
stranded trip; the fleet has no spares (every bus is regular). Writes ``days.csv``,
``fleets.csv`` and ``paired.csv`` into ``--out`` and prints the paired table.
Exit status: 0 ok, 2 bad input (one line on stderr).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path


from ecp.errors import InputError
from scenarios.app import prepare
from scenarios.config import default_scenario, load_scenario
from scheduler.fair_study import TRAFFIC, fleet_search_start, print_paired_table, run_study


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenarios.fair_replay", description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=None, help="scenario file (default: the built-in one)")
    ap.add_argument("--until", default=None, metavar="HH:MM", help="only the trips departing before this")
    ap.add_argument("--seeds", type=int, default=10, help="seeds 1..N")
    ap.add_argument("--dt", type=float, default=30.0, help="replay step [s]")
    ap.add_argument("--max-extra", type=int, default=8, help="buses above the plan's lower bound to try")
    ap.add_argument("--traffic", nargs="+", choices=TRAFFIC, default=["normal", "heavy"])
    ap.add_argument("--out", type=Path, default=Path("out/fair_replay"))
    args = ap.parse_args(argv)
    try:
        if args.seeds < 2:
            raise InputError("--seeds: at least 2 for an interval")
        if args.scenario is not None and not args.scenario.is_file():
            raise InputError(f"--scenario: {args.scenario}: file not found")
        scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
        prep = prepare(scenario, args.until)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    inst = prep.instance

    def instance_of(n: int):
        return dataclasses.replace(inst, fleet=dataclasses.replace(inst.fleet, n_buses=n, n_spares=0))

    print(f"{scenario.meta.name}: {len(inst.timetable)} trips, plan {prep.plan.fleet_size} buses "
          f"({prep.plan.method}), search from {fleet_search_start(prep.plan)} buses", flush=True)
    days, fleets = run_study(range(1, args.seeds + 1), args.dt, args.max_extra, args.traffic, args.out,
                             instance_of, prep.plan, prep.wiring.dynamic)
    print_paired_table(fleets, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
