"""The LP (column-generation) fleet bound (scheduler.lp_bound): never above the exact optimum,
and stronger than the chain bound where the lines' shortages coincide."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings

from scheduler.lns import solve_lns
from scheduler.lp_bound import _Master, lp_bound, time_groups
from scheduler.model import BatterySpec, Charger
from scheduler.connections import TripArrays
from scheduler.plan import StaticPlanConfig, planning_energy
from scheduler.synthetic import synthetic_instance
from tests.scheduler.sched_helpers import two_terminal_instance
from tests.scheduler.test_sched_bounds import arrays
from tests.scheduler.test_sched_lns import window_duplicate_day
from tests.scheduler.test_sched_static_plan import BUFFER_CASE, CFG, brute_force_fleet, tiny_instance


def test_the_master_duals_add_up_to_its_optimum():
    # three trips, columns {0, 1} and {1, 2} and the singletons: the optimum covers with
    # {0, 1} + {1, 2} = 2, and by LP duality the covering duals sum to it
    m = _Master(np.arange(3))
    for chain in ([0], [1], [2], [0, 1], [1, 2]):
        assert m.add(chain)
    assert not m.add([0, 1])  # a column already in the master is not added twice
    z, y = m.solve()
    assert abs(z - 2.0) < 1e-9 and abs(y.sum() - 2.0) < 1e-9 and (y >= 0).all()


def test_two_trips_too_heavy_for_one_pack_need_two_buses():
    # the chain bound's hand case (test_sched_bounds): t2 cannot follow t1 on one pack
    inst = two_terminal_instance([("t1", 0, 1000, "A", "B", 120), ("t2", 2000, 3000, "B", "A", 120)])
    r = lp_bound(inst, arrays(inst), CFG.min_charge_s)
    assert (r.value, r.converged) == (2, True)


def test_a_charge_in_the_layover_lets_one_bus_drive_two_of_three_trips():
    # the chain bound's second hand case: chains t1 -> t2 and t1 -> t3 (via a charge), never
    # all three, so the LP covers the three trips with at least 1.5 buses: 2
    inst = two_terminal_instance([("t1", 0, 1000, "A", "B", 120), ("t2", 1300, 2300, "B", "A", 120),
                                  ("t3", 2600, 3600, "A", "B", 120)], chargers=(Charger("cB", "B", 200e3),))
    r = lp_bound(inst, arrays(inst), CFG.min_charge_s)
    assert r.value == 2 and r.converged and abs(r.lp_lower - 2.0) < 1e-6


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tiny_instance())
@example(BUFFER_CASE)
@example(window_duplicate_day())
def test_the_lp_bound_never_exceeds_the_exact_optimum(inst):
    ta = arrays(inst)
    best = brute_force_fleet(inst, CFG)
    full = lp_bound(inst, ta, CFG.min_charge_s)
    assert full.value <= best
    # it stops when the LP is solved or when its bound and the master's optimum round up alike
    assert full.converged or full.value == math.ceil(full.lp_upper - 1e-6)
    assert full.lp_lower <= full.lp_upper + 1e-6
    # stopped after one round it is weaker, never wrong; rows grouped by the hour likewise
    assert lp_bound(inst, ta, CFG.min_charge_s, max_rounds=1).value <= full.value
    hourly = lp_bound(inst, ta, CFG.min_charge_s, groups=time_groups(ta.departure_s, 3600.0))
    assert hourly.value <= best and (not hourly.converged or hourly.lp_lower <= full.lp_upper + 1e-6)


def test_it_proves_a_two_line_day_optimal_where_the_chain_bound_cannot():
    # docs/perf.md: 2 lines every 900 s, 05:00-10:00, 2.5 kWh/km on 150 kWh packs. The chain
    # bound gives 13 and the search 14; the LP's optimum is above 13, so 14 is optimal.
    day = synthetic_instance(n_lines=2, start_s=5 * 3600, end_s=10 * 3600, headway_s=900, kwh_per_km=2.5,
                             battery=BatterySpec(capacity_j=150 * 3.6e6), n_buses=30, seed=0)
    cfg = StaticPlanConfig()
    ta = TripArrays.build(day, planning_energy(day, cfg.safety_margin), cfg.arrival_buffer_soc,
                          cfg.parked_power_w)
    plan = solve_lns(day, cfg)
    r = lp_bound(day, ta, cfg.min_charge_s)
    assert plan.lower_bound.chain == 13 and plan.fleet_size == 14
    assert r.value == 14 and r.lp_lower > 13.0
    assert np.isfinite(r.lp_upper) and r.lp_upper >= r.lp_lower


@pytest.mark.parametrize("kw", [{"energy_step_j": 0.0}, {"smoothing": 1.0}, {"columns_per_round": 0}])
def test_bad_parameters_are_refused_with_the_name(kw):
    inst = two_terminal_instance([("t1", 0, 1000, "A", "B", 20)])
    with pytest.raises(ValueError, match="^lp_bound:"):
        lp_bound(inst, arrays(inst), CFG.min_charge_s, **kw)
