"""The large-day planner (scheduler.lns): feasible, never better than the exact MILP, seeded."""
import dataclasses

import numpy as np

import pytest
from hypothesis import HealthCheck, example, given, settings

from ecp.errors import InputError
from scheduler.heuristic import solve_heuristic
from scheduler.lns import solve_lns
from scheduler.milp import solve_milp
from scheduler import model as M
from scheduler.model import BatterySpec
from scheduler.plan import StaticPlanConfig, check_plan
from scheduler.static_plan import plan_static
from scheduler.synthetic import synthetic_instance
from tests.scheduler.test_sched_static_plan import CFG, tiny_instance


def tight_day(seed=0, points=1):
    """Energy-tight: 2.5 kWh/km on a 150 kWh pack, one plug per terminal charger."""
    return synthetic_instance(n_lines=2, start_s=5 * 3600, end_s=11 * 3600, headway_s=900, kwh_per_km=2.5,
                              battery=BatterySpec(capacity_j=150 * 3.6e6), terminal_points=points, seed=seed)


def window_duplicate_day():
    """The day Hypothesis found on which the window destroy returned the trips of a block it
    broke twice, so the repair put t5 into two blocks (3 buses against the MILP's 2)."""
    def trip(tid, direction, dep, arr, origin, dest, energy_j):
        return M.Trip(tid, "L", direction, dep, arr, origin, dest, 10000.0, energy_j)

    trips = (trip("t3", 1, 0.0, 600.0, "B", "A", 396e6), trip("t2", 0, 1200.0, 1800.0, "A", "B", 244.8e6),
             trip("t4", 0, 3600.0, 4500.0, "A", "B", 72e6), trip("t5", 0, 4200.0, 4800.0, "A", "B", 72e6),
             trip("t0", 0, 6600.0, 7200.0, "A", "B", 72e6), trip("t1", 0, 6600.0, 7200.0, "A", "B", 72e6))
    battery = M.BatterySpec(capacity_j=1036.8e6, soc_min=0.1, soc_max=0.95, reserve_soc=0.2, initial_soc=0.95)
    deadheads = M.DeadheadMatrix(locations=("A", "B", "depot"),
                                 time_s=np.array([[0., 600., 300.], [600., 0., 300.], [300., 300., 0.]]),
                                 distance_m=np.array([[0., 1e4, 3e3], [1e4, 0., 3e3], [3e3, 3e3, 0.]]),
                                 energy_j=np.array([[0., 28.8e6, 10.8e6], [28.8e6, 0., 10.8e6], [10.8e6, 10.8e6, 0.]]))
    fleet = M.Fleet(n_buses=5, n_spares=0, depot="depot", battery=battery)
    return M.Instance(timetable=M.Timetable(trips=trips), fleet=fleet, chargers=(), deadheads=deadheads,
                      tariff=M.TouTariff(bands=((0.0, 0.2),)), min_turnaround_s=300.0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tiny_instance())
@example(window_duplicate_day())
def test_small_days_never_beat_the_milp_optimum(inst):
    exact = solve_milp(inst, CFG)
    assert exact is not None and exact.status == "optimal"
    plan = solve_lns(inst, dataclasses.replace(CFG, lns_iterations=30))
    assert check_plan(plan, inst, CFG.min_charge_s) == []
    assert plan.fleet_size >= exact.fleet_size >= plan.lower_bound.value


@pytest.mark.parametrize("seed, points", [(0, 1), (3, 2)])
def test_tight_days_are_feasible_and_no_worse_than_the_heuristic(seed, points):
    inst = tight_day(seed, points)
    cfg = StaticPlanConfig(lns_iterations=40)
    plan = solve_lns(inst, cfg)
    assert plan.method == "lns"
    # every trip once, connections, turnaround, energy and plugs, re-simulated independently
    assert check_plan(plan, inst, cfg.min_charge_s) == []
    assert plan.lower_bound.value <= plan.fleet_size <= solve_heuristic(inst, cfg).fleet_size
    assert 1 <= plan.lower_bound.chain <= plan.fleet_size  # the search computes the chain bound


def test_the_same_seed_gives_the_same_plan():
    inst = tight_day(1)
    cfg = StaticPlanConfig(lns_iterations=30, lns_seed=7)
    a, b = solve_lns(inst, cfg), solve_lns(inst, cfg)
    assert (a.blocks, a.charging) == (b.blocks, b.charging)


def test_auto_takes_the_search_above_the_milp_size_limit():
    inst = tight_day(2)
    cfg = StaticPlanConfig(milp_max_trips=10, lns_iterations=5)
    assert plan_static(inst, cfg).method in ("lns", "heuristic")
    assert plan_static(inst, cfg, "lns").method in ("lns", "heuristic")


@pytest.mark.parametrize("field, value", [("lns_iterations", -1), ("lns_time_limit_s", 0.0),
                                          ("lns_destroy_blocks", 0)])
def test_bad_search_budgets_are_refused(field, value):
    with pytest.raises(InputError, match=rf"^{field}: out of range"):
        StaticPlanConfig(**{field: value})
