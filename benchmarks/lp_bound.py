"""The LP (column-generation) fleet bound against the chain bound and the planner, as JSON.

Days: ``small-10h`` / ``small-11h`` / ``small-12h`` are docs/perf.md's 2-line energy-tight days
(every 900 s, 2.5 kWh/km on 150 kWh packs, 80-112 trips; the MILP cannot close them in 300 s);
``tight`` / ``moderate`` / ``base`` are benchmarks/large_day.py's 1,496-trip days. Prints the
trips, the chain bound and the LNS fleet (``scheduler.lns``), and the LP bound
(``scheduler.lp_bound``): its value, the Farley lower bound and the restricted master's optimum
it reached, whether the LP was solved, rounds, columns and seconds. ``--band-s`` aggregates the
master's rows by departure band (and ``--by-line`` by line too): faster, weaker.

    python benchmarks/lp_bound.py [--day small-10h] [--seconds 120] [--band-s 0] [--by-line]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from a checkout

from scheduler.connections import TripArrays  # noqa: E402
from scheduler.lns import solve_lns  # noqa: E402
from scheduler.lp_bound import lp_bound, time_groups  # noqa: E402
from scheduler.model import BatterySpec  # noqa: E402
from scheduler.plan import StaticPlanConfig, planning_energy  # noqa: E402
from scheduler.synthetic import synthetic_instance  # noqa: E402

PACK_150 = BatterySpec(capacity_j=150 * 3.6e6)
SMALL = {f"small-{e}h": dict(n_lines=2, start_s=5 * 3600, end_s=e * 3600, headway_s=900, kwh_per_km=2.5,
                             battery=PACK_150, n_buses=30, seed=s) for e, s in ((10, 0), (11, 1), (12, 2))}
LARGE = {"tight": dict(kwh_per_km=2.5, battery=PACK_150), "moderate": dict(kwh_per_km=1.8, battery=PACK_150),
         "base": {}}


def _day(name: str):
    if name in SMALL:
        return synthetic_instance(**SMALL[name])
    return synthetic_instance(n_lines=8, start_s=5 * 3600, end_s=24 * 3600, headway_s=730, n_buses=100,
                              n_spares=5, terminal_points=3, seed=1, **LARGE[name])


def _args(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--day", choices=sorted(SMALL) + sorted(LARGE), default="small-10h")
    ap.add_argument("--seconds", type=float, default=120.0, help="time limit of the LP bound [s]")
    ap.add_argument("--band-s", type=float, default=0.0, help="row bands by departure [s]; 0: one row a trip")
    ap.add_argument("--by-line", action="store_true", help="with --band-s, bands per line")
    args = ap.parse_args(argv)
    if not 0 < args.seconds <= 86400 or args.band_s < 0 or (args.by_line and not args.band_s):
        print("lp_bound: --seconds must be in (0, 86400], --band-s >= 0, --by-line needs --band-s",
              file=sys.stderr)
        raise SystemExit(2)
    return args


def main(argv=None) -> int:
    args = _args(argv)
    day = _day(args.day)
    cfg = StaticPlanConfig()
    ta = TripArrays.build(day, planning_energy(day, cfg.safety_margin), cfg.arrival_buffer_soc,
                          cfg.parked_power_w)
    groups = None
    if args.band_s:
        groups = time_groups(ta.departure_s, args.band_s)
        if args.by_line:
            line = np.unique([t.line_id for t in day.timetable.trips], return_inverse=True)[1]
            groups = np.unique(groups * (line.max() + 1) + line, return_inverse=True)[1]
    t0 = time.perf_counter()
    plan = solve_lns(day, cfg)
    t_lns = time.perf_counter() - t0
    lp = lp_bound(day, ta, cfg.min_charge_s, time_limit_s=args.seconds, groups=groups)
    out = {
        "benchmark": "lp_bound", "day": args.day, "trips": len(day.timetable),
        "rows": len(day.timetable) if groups is None else int(groups.max()) + 1,
        "lower_bound_chain": plan.lower_bound.chain, "lower_bound_overlap_energy":
            max(plan.lower_bound.overlap, plan.lower_bound.energy),
        "lns_fleet": plan.fleet_size, "lns_seconds": round(t_lns, 2),
        "lp": {"bound": lp.value, "farley_lower": round(lp.lp_lower, 4), "master_optimum": round(lp.lp_upper, 4),
               "solved": lp.converged, "rounds": lp.rounds, "columns": lp.columns,
               "seconds": round(lp.seconds, 2), "time_limit_s": args.seconds},
        "best_bound": max(plan.lower_bound.value, lp.value),
        "lns_proven_optimal": plan.fleet_size <= max(plan.lower_bound.value, lp.value),
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
