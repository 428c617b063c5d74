"""The chain bound (scheduler.bounds): hand-calculated cases, and never above the exact optimum."""
import numpy as np

from hypothesis import HealthCheck, example, given, settings

from scheduler.bounds import _ArcTable, chain_bound, fleet_lower_bound, longest_chains
from scheduler.connections import TripArrays
from scheduler.milp import solve_milp
from scheduler.model import Charger
from scheduler.plan import check_plan, planning_energy
from tests.scheduler.sched_helpers import two_terminal_instance
from tests.scheduler.test_sched_lns import window_duplicate_day
from tests.scheduler.test_sched_static_plan import BUFFER_CASE, CFG, brute_force_fleet, tiny_instance


def arrays(inst, cfg=CFG):
    return TripArrays.build(inst, planning_energy(inst, cfg.safety_margin), cfg.arrival_buffer_soc)


def every_window(inst):
    """Window starts at every departure (as fractions of the span): all windows of a small day."""
    ta = arrays(inst)
    first, span = ta.departure_s.min(), ta.arrival_s.max() - ta.departure_s.min()
    return tuple(float(f) for f in np.unique((ta.departure_s - first) / span))


def test_two_trips_too_heavy_for_one_pack_need_two_buses():
    # 288 kWh pack, pull-out 3 kWh: t1 starts with 0.95 * 288 - 3 = 270.6 kWh and ends with
    # 150.6; t2 must start with 120 + (0.10 + 0.03) * 288 = 157.44: one bus drives one trip, so
    # the chain bound is ceil(2 / 1) = 2, while the energy bound sees 240 kWh of 244.8 usable (1)
    inst = two_terminal_instance([("t1", 0, 1000, "A", "B", 120), ("t2", 2000, 3000, "B", "A", 120)])
    ta = arrays(inst)
    bound = fleet_lower_bound(inst, ta.energy_j, ta, CFG.min_charge_s)
    assert (bound.overlap, bound.energy, bound.chain) == (1, 1, 2)
    assert solve_milp(inst, CFG).fleet_size == 2


def test_a_charge_in_the_layover_makes_a_chain_of_two():
    # a 200 kW charger at B (190 kW into the pack): t1 -> t2 charges for the 300 s layover,
    # 150.6 + 15.83 = 166.4 >= 157.44 kWh, so t2 can follow t1; at A there is no charger and t2
    # ends with 46.4 kWh, so t3 cannot follow t2. t1 -> t3 deadheads B -> A (600 s, 8 kWh) and
    # charges for the 1,000 s before it: 150.6 - 8 + 52.8 = 195.4 kWh, so chains are 1, 2, 2
    # and three trips need ceil(3 / 2) = 2 buses
    inst = two_terminal_instance([("t1", 0, 1000, "A", "B", 120), ("t2", 1300, 2300, "B", "A", 120),
                                  ("t3", 2600, 3600, "A", "B", 120)], chargers=(Charger("cB", "B", 200e3),))
    ta = arrays(inst)
    arcs = _ArcTable.build(inst, ta, CFG.min_charge_s)
    pull = 0.95 * inst.fleet.battery.capacity_j - ta.pullout_energy_j
    assert longest_chains(inst, ta, arcs, pull, np.ones(3, bool)).tolist() == [1, 2, 2]
    assert chain_bound(inst, ta, CFG.min_charge_s) == 2
    assert solve_milp(inst, CFG).fleet_size == 2


def test_windows_later_in_the_day_start_with_the_most_a_bus_can_hold():
    # a window from t2 on may begin mid-block, with up to max(pull-out energy 270.6, charge cap
    # 0.8 * 288 = 230.4) kWh; t2 -> t3 charges 19 kW for 1,000 s at A, 5.3 kWh, to 155.9 < 157.44:
    # still one 120 kWh trip per bus, so every window gives n_w buses
    inst = two_terminal_instance([("t1", 0, 1000, "A", "B", 120), ("t2", 2000, 3000, "B", "A", 120),
                                  ("t3", 4000, 5000, "A", "B", 120)], chargers=(Charger("cA", "A", 20e3),))
    ta = arrays(inst)
    assert chain_bound(inst, ta, CFG.min_charge_s, window_starts=every_window(inst)) == 3
    assert chain_bound(inst, ta, CFG.min_charge_s, window_starts=()) == 3  # the window from t1 alone
    assert solve_milp(inst, CFG).fleet_size == 3


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tiny_instance())
@example(BUFFER_CASE)
@example(window_duplicate_day())
def test_the_chain_bound_never_exceeds_the_exact_optimum(inst):
    # brute force: the least fleet over all partitions of the trips into blocks that
    # simulate_block accepts with full-window charging (plugs never bind: 6 plugs, <= 6 trips)
    ta = arrays(inst)
    bound = chain_bound(inst, ta, CFG.min_charge_s, window_starts=every_window(inst))
    assert bound <= brute_force_fleet(inst, CFG)
    exact = solve_milp(inst, CFG)
    assert exact.status == "optimal" and check_plan(exact, inst, CFG.min_charge_s) == []
    assert exact.lower_bound.value <= exact.fleet_size
