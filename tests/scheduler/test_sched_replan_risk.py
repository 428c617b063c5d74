"""The re-plan's stranding risk: ``ReplanWeights.strand`` times the probability that a bus ends
its trip below ``soc_min`` (the trip's energy normal around the estimate)."""

import numpy as np
import pytest
from scipy.stats import norm

from ebus.glossary import J_PER_KWH
from ecp.errors import InputError
from scenarios.config import default_scenario
from scheduler.dynamic import DynamicConfig, DynamicDispatcher
from scheduler.protocol import BusObservation, BusState
from scheduler.replan import FleetState, ReplanWeights, UpcomingTrips, replan
from tests.scheduler.sched_helpers import two_terminal_instance
from tests.scheduler.test_sched_dynamic_margin import RATIOS, learned

C_J = 100 * J_PER_KWH
ZERO = np.zeros((1, 1))


def one_trip(energies_kwh: list[float], weights: ReplanWeights, sd_kwh: float | None = 2.0,
             spare: tuple[bool, ...] | None = None) -> int:
    """The bus a re-plan gives one 20 kWh trip (incumbent bus 0) among buses of these energies,
    all idle where the trip starts, no charger, no deadhead."""
    n = len(energies_kwh)
    fs = FleetState(np.zeros(n), np.zeros(n, dtype=int), np.array(energies_kwh) * J_PER_KWH, np.zeros(n),
                    np.array(spare or (False,) * n), np.ones(n, dtype=bool))
    up = UpcomingTrips(np.array([600.0]), np.array([0]), np.array([0]), np.array([20 * J_PER_KWH]),
                       np.array([1800.0]), np.array([0]), None if sd_kwh is None else np.array([sd_kwh * J_PER_KWH]))
    return int(replan(fs, up, ZERO, ZERO, C_J, soc_min=0.1, reserve_soc=0.3, charge_cap_soc=0.95,
                      buffer_soc=0.02, weights=weights)[0])


def test_without_the_risk_term_the_incumbent_near_the_floor_keeps_its_trip():
    # bus 0 ends at 15 kWh, 5 kWh above soc_min: feasible (>= 12 kWh), and it is the incumbent
    assert one_trip([35.0, 60.0], ReplanWeights()) == 0


def test_the_risk_term_is_the_normal_tail_probability_times_the_weight():
    # the swap to bus 1 (ends at 40 kWh, risk ~0) costs w.swap = 60; bus 0's risk is
    # w.strand * P(E > 25 kWh) with E ~ N(20, 2) kWh: the choice flips where the two are equal
    p0 = norm.sf(5.0 / 2.0)  # an independent reference for the tail probability
    p1 = norm.sf(40.0 / 2.0)
    flip = 60.0 / (p0 - p1)
    assert one_trip([35.0, 60.0], ReplanWeights(strand=flip * 0.999)) == 0
    assert one_trip([35.0, 60.0], ReplanWeights(strand=flip * 1.001)) == 1


def test_the_risk_is_soft_a_sole_feasible_bus_still_takes_the_trip():
    assert one_trip([35.0], ReplanWeights(strand=1e6)) == 0
    # a 0.6 % risk (186) moves the trip to a regular bus but does not call out a spare (3000)
    assert one_trip([35.0, 60.0], ReplanWeights(strand=30_000.0)) == 1
    assert one_trip([35.0, 60.0], ReplanWeights(strand=30_000.0), spare=(False, True)) == 0


def test_the_risk_term_needs_the_trips_energy_spread():
    with pytest.raises(ValueError, match="energy_sd_j"):
        one_trip([35.0, 60.0], ReplanWeights(strand=1.0), sd_kwh=None)


def test_the_dispatchers_spread_is_the_cv_until_the_line_has_scattered_more():
    d = learned(DynamicConfig(energy_cv=0.1), RATIOS[:1])  # one completed trip: the cv only
    assert d.energy_sd(len(d.line) - 1, 21.0 * J_PER_KWH) == pytest.approx(2.1 * J_PER_KWH)
    wide = [1.0, 1.4, 0.7, 1.1]
    d = learned(DynamicConfig(energy_cv=0.01), wide)  # 20 kWh planned, the ratios' EW sd is wider
    assert d.energy_sd(len(d.line) - 1, 21.0 * J_PER_KWH) == pytest.approx(20.0 * J_PER_KWH * np.sqrt(d.var_e["L"]))
    assert d.energy_sd(len(d.line) - 1, 21.0 * J_PER_KWH) > 0.01 * 21.0 * J_PER_KWH


def test_the_risk_keys_are_scenario_keys_left_out_of_run_ids_at_their_defaults():
    sc = default_scenario()
    d = sc.to_dict()["dynamic"]
    assert "energy_cv" not in d and "strand" not in d["weights"]  # stored runs keep their ids
    on = sc.replace(**{"dynamic.weights.strand": 30_000.0, "dynamic.energy_cv": 0.15})
    assert on.dynamic.weights.strand == 30_000.0 and on.dynamic.energy_cv == 0.15
    assert on.to_dict()["dynamic"]["weights"]["strand"] == 30_000.0
    with pytest.raises(InputError, match="strand"):
        sc.replace(**{"dynamic.weights.strand": -1.0})
    with pytest.raises(InputError, match="energy_cv"):
        sc.replace(**{"dynamic.energy_cv": 0.0})


def queued_bus(strand: float) -> list[str]:
    """The bus the dispatcher queues for one 60 kWh trip from A when two idle buses wait there:
    bus_000 would end 1 kWh above its floor of soc_min + buffer, bus_001 with 100 kWh to spare."""
    trips = [("t0", 600.0, 2400.0, "A", "B", 60.0)]
    d = DynamicDispatcher(two_terminal_instance(trips, n_buses=2), None,
                          DynamicConfig(weights=ReplanWeights(strand=strand)))
    d.observe(0.0, [BusObservation("bus_000", 0.34, BusState.IDLE, location="A"),
                    BusObservation("bus_001", 0.80, BusState.IDLE, location="A")])
    d.control(0.0)
    return [b for b, q in d.queue.items() if q == ["t0"]]


def test_the_dispatcher_sends_the_bus_with_headroom_only_with_the_risk_term():
    assert queued_bus(0.0) == ["bus_000"]  # a tie without it: the first bus, near its floor
    assert queued_bus(30_000.0) == ["bus_001"]
