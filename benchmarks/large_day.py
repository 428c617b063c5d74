"""The static planner on a real-sized day: fleet against the lower bound, as JSON.

A synthetic 1,496-trip day (8 lines, 05:00-24:00, both directions every 730 s, 40 min trips,
the large day of benchmarks/replan.py). ``--day tight`` (default) makes it energy-tight:
2.5 kWh/km on 150 kWh packs, so a bus needs a terminal charge every round trip and the
best-fit heuristic runs buses flat; ``--day moderate`` 1.8 kWh/km on 150 kWh (a bus needs one
longer charge in the day); ``--day base`` keeps 1.3 kWh/km on 288 kWh packs. Prints
trips, the lower bounds (overlap, energy and chain, ``scheduler.bounds``) and their max, fleet and seconds of the
large-neighbourhood search (``scheduler.lns``) and of the best-fit heuristic measured in the
same run, the gaps to the bound in percent, and whether the search met the issue-15 goal
(within 5 % of the bound in at most 60 s).

    python benchmarks/large_day.py [--day tight|moderate|base] [--iterations 100] [--seed 0]
                                   [--time-limit-s 55]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from a checkout

from scheduler.heuristic import solve_heuristic  # noqa: E402
from scheduler.lns import solve_lns  # noqa: E402
from scheduler.model import BatterySpec  # noqa: E402
from scheduler.plan import StaticPlanConfig, check_plan  # noqa: E402
from scheduler.synthetic import synthetic_instance  # noqa: E402

TARGET_GAP_PERCENT = 5.0
TARGET_SECONDS = 60.0
DAYS = {"tight": dict(kwh_per_km=2.5, battery=BatterySpec(capacity_j=150 * 3.6e6)),
        "moderate": dict(kwh_per_km=1.8, battery=BatterySpec(capacity_j=150 * 3.6e6)), "base": {}}


def _args(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--day", choices=sorted(DAYS), default="tight")
    ap.add_argument("--iterations", type=int, default=StaticPlanConfig.lns_iterations)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit-s", type=float, default=StaticPlanConfig.lns_time_limit_s)
    args = ap.parse_args(argv)
    if args.iterations < 0 or not 0 < args.time_limit_s <= 86400:
        print("large_day: --iterations must be >= 0 and --time-limit-s in (0, 86400]", file=sys.stderr)
        raise SystemExit(2)
    return args


def main(argv=None) -> int:
    args = _args(argv)
    day = synthetic_instance(n_lines=8, start_s=5 * 3600, end_s=24 * 3600, headway_s=730, n_buses=100,
                             n_spares=5, terminal_points=3, seed=1, **DAYS[args.day])
    cfg = StaticPlanConfig(lns_iterations=args.iterations, lns_seed=args.seed,
                           lns_time_limit_s=args.time_limit_s)
    t0 = time.perf_counter()
    plan = solve_lns(day, cfg)
    t_lns = time.perf_counter() - t0
    t0 = time.perf_counter()
    heur = solve_heuristic(day, cfg)
    t_heur = time.perf_counter() - t0
    bound = plan.lower_bound.value
    gap = 100.0 * (plan.fleet_size - bound) / bound
    out = {
        "benchmark": "large_day", "day": args.day, "trips": len(day.timetable),
        "lower_bound": bound, "lower_bound_overlap": plan.lower_bound.overlap,
        "lower_bound_energy": plan.lower_bound.energy, "lower_bound_chain": plan.lower_bound.chain,
        "gap_percent_against_overlap_and_energy": round(
            100.0 * (plan.fleet_size - max(plan.lower_bound.overlap, plan.lower_bound.energy))
            / max(plan.lower_bound.overlap, plan.lower_bound.energy), 2),
        "lns": {"fleet": plan.fleet_size, "method": plan.method, "seconds": round(t_lns, 2),
                "gap_percent": round(gap, 2), "iterations": args.iterations, "seed": args.seed,
                "violations": len(check_plan(plan, day, cfg.min_charge_s))},
        "heuristic": {"fleet": heur.fleet_size, "seconds": round(t_heur, 2),
                      "gap_percent": round(100.0 * (heur.fleet_size - bound) / bound, 2)},
        "lns_vs_heuristic_time_ratio": round(t_lns / t_heur, 1),
        "target_gap_percent": TARGET_GAP_PERCENT, "target_seconds": TARGET_SECONDS,
        "meets_gap_target": gap <= TARGET_GAP_PERCENT, "meets_time_target": t_lns <= TARGET_SECONDS,
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
