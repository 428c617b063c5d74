"""Latency of one dynamic re-plan (100 buses, ~1,500 trips/day) and static solve times, as JSON.

Ratios are against baselines measured in the same run: the re-plan vs. a trivial greedy assignment on
the same state; the MILP (medium day) and the heuristic (large day) vs. the heuristic on the medium day.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from a checkout

from scheduler.dynamic import DynamicDispatcher
from scheduler.heuristic import solve_heuristic
from scheduler.milp import solve_milp
from scheduler.model import BatterySpec
from scheduler.plan import StaticPlanConfig
from scheduler.replan import UpcomingTrips, greedy_assign, replan
from scheduler.replay import ReplayConfig, replay
from scheduler.synthetic import synthetic_instance


def median_time(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main() -> None:
    large = synthetic_instance(n_lines=8, start_s=5 * 3600, end_s=24 * 3600, headway_s=730, n_buses=100,
                               n_spares=5, terminal_points=3, seed=1)
    cfg = StaticPlanConfig()
    heur = solve_heuristic(large, cfg)
    # a mid-day state: replay the dynamic dispatcher until 12:00 and snapshot it
    disp = DynamicDispatcher(large, heur)
    t_snap = 12 * 3600.0

    cut = synthetic_instance(n_lines=8, start_s=5 * 3600, end_s=t_snap, headway_s=730, n_buses=100, n_spares=5,
                             terminal_points=3, seed=1)
    replay(cut, disp_cut := DynamicDispatcher(cut, None), seed=1, traffic="normal", config=ReplayConfig(dt_s=30.0))
    disp.obs = disp_cut.obs
    disp.trip_start = disp_cut.trip_start
    now = t_snap - 1800.0
    b = large.fleet.battery
    dh = large.deadheads
    ratio_e, ratio_d = disp._ratios()
    fs = disp.fleet_state(now, ratio_e)
    pend = np.nonzero((disp.dep >= now) & (disp.dep <= now + disp.cfg.horizon_s))[0]
    up = UpcomingTrips(disp.dep[pend], disp.orig[pend], disp.dest[pend],
                       np.array([disp.energy_estimate(k, ratio_e) for k in pend]), disp.planned_dur[pend],
                       np.full(len(pend), -1))
    args = (fs, up, dh.time_s, dh.energy_j, b.capacity_j, b.soc_min, b.reserve_soc)
    t_replan = median_time(lambda: replan(*args, disp.cap_soc), 50)
    t_greedy = median_time(lambda: greedy_assign(*args), 50)
    t_full = median_time(lambda: (disp.__setattr__("force", True), disp._prepare(now)), 20)
    medium = synthetic_instance(n_lines=2, start_s=5 * 3600, end_s=12 * 3600, headway_s=900, kwh_per_km=2.5,
                                battery=BatterySpec(capacity_j=150 * 3.6e6), seed=0)
    t0 = time.perf_counter()
    milp_plan = solve_milp(medium, StaticPlanConfig(milp_time_limit_s=30.0))
    t_milp = time.perf_counter() - t0
    med_heur = solve_heuristic(medium, cfg)
    t_med_heur = median_time(lambda: solve_heuristic(medium, cfg), 5)
    t_large_heur = median_time(lambda: solve_heuristic(large, cfg), 3)
    out = {
        "large_day": {"buses": large.fleet.n_buses, "trips": len(large.timetable), "trips_in_horizon": int(len(pend))},
        "replan_median_s": t_replan,
        "replan_with_state_building_median_s": t_full,
        "greedy_baseline_median_s": t_greedy,
        "replan_vs_greedy_ratio": t_replan / t_greedy,
        "replan_target_s": 0.05,
        "replan_meets_target": t_full <= 0.05,
        "assigned_replan": int((replan(*args, disp.cap_soc) >= 0).sum()),
        "assigned_greedy": int((greedy_assign(*args) >= 0).sum()),
        "milp_medium": {"trips": len(medium.timetable), "solve_s": t_milp, "status": milp_plan.status if milp_plan else None,
                        "fleet": milp_plan.fleet_size if milp_plan else None, "lower_bound": med_heur.lower_bound.value,
                        "heuristic_fleet": med_heur.fleet_size, "heuristic_s": t_med_heur,
                        "milp_vs_heuristic_time_ratio": t_milp / t_med_heur},
        "heuristic_large": {"trips": len(large.timetable), "solve_s": t_large_heur, "fleet": heur.fleet_size,
                            "lower_bound": heur.lower_bound.value,
                            "time_ratio_vs_medium_heuristic": t_large_heur / t_med_heur},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
