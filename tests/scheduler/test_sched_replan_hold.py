"""The dispatcher's hold rule (``[dynamic] hold_to_charge``): a trip may wait while a bus that
stands at a charger charges the energy it lacks, as static's executor holds a trip."""

import numpy as np

from ebus.glossary import J_PER_KWH
from scenarios.config import default_scenario
from scheduler.dynamic import DynamicConfig, DynamicDispatcher
from scheduler.model import Charger
from scheduler.protocol import BusObservation, BusState, CancelTrip, StartCharging, StartTrip, StopCharging
from scheduler.replan import FleetState, ReplanWeights, UpcomingTrips, replan
from tests.scheduler.sched_helpers import two_terminal_instance

C_J = 100 * J_PER_KWH
ZERO = np.zeros((1, 1))
RATE_W = 150_000.0


def held(energy_kwh: float, rate_w: float = RATE_W, max_late_s: float = 900.0, hold: bool = True,
         ready_s: float = 600.0, trip_kwh: float = 20.0) -> int:
    """The bus (0, or -1 for none) a re-plan gives one trip departing at 600 s to one bus standing
    where the trip starts, ready at ``ready_s``, charging at ``rate_w`` there (cap 80 kWh)."""
    fs = FleetState(np.array([ready_s]), np.zeros(1, dtype=int), np.array([energy_kwh * J_PER_KWH]),
                    np.array([rate_w]), np.array([False]), np.ones(1, dtype=bool))
    up = UpcomingTrips(np.array([600.0]), np.array([0]), np.array([0]), np.array([trip_kwh * J_PER_KWH]),
                       np.array([1800.0]), np.array([0]))
    out = replan(fs, up, ZERO, ZERO, C_J, soc_min=0.1, reserve_soc=0.3, charge_cap_soc=0.8,
                 buffer_soc=0.02, max_late_s=max_late_s, weights=ReplanWeights(), hold_to_charge=hold)
    return int(out[0])


def test_a_short_bus_at_a_charger_takes_the_trip_late_by_the_time_to_charge_its_deficit():
    # the trip needs 20 + 12 = 32 kWh at departure; the bus has 27: 5 kWh at 150 kW is 120 s
    assert held(27.0) == 0
    assert held(27.0, hold=False) == -1  # without the rule the trip has no bus
    assert held(27.0, rate_w=0.0) == -1  # where it cannot charge, it cannot hold
    assert held(27.0, max_late_s=119.0) == -1 and held(27.0, max_late_s=121.0) == 0
    # a bus that also arrives late holds on top of its own lateness
    assert held(27.0, ready_s=1380.0, max_late_s=900.0) == 0
    assert held(27.0, ready_s=1390.0, max_late_s=900.0) == -1
    assert held(40.0, rate_w=0.0) == 0  # enough energy: no hold, no charger needed


def test_the_hold_never_charges_beyond_the_charging_cap():
    # a bus at 50 kWh: a 60 kWh trip needs 72 kWh at departure, within the 80 kWh cap, so it holds;
    # a 70 kWh trip needs 82 kWh, above the cap, and stays unassigned however long it may wait
    assert held(50.0, trip_kwh=60.0, max_late_s=3600.0) == 0
    assert held(50.0, trip_kwh=70.0, max_late_s=3600.0) == -1


def dispatcher_at_departure(hold: bool) -> tuple[list, DynamicDispatcher]:
    """Commands for an idle bus at the charger's terminal that fails the energy check at its
    trip's departure, and the dispatcher."""
    inst = two_terminal_instance([("t0", 600.0, 2400.0, "A", "B", 20.0)], n_buses=1, depot_time_s=0.0,
                                 chargers=(Charger("cA", "A", RATE_W),))
    d = DynamicDispatcher(inst, None, DynamicConfig(hold_to_charge=hold))
    # SOC 0.19, below the default reserve (0.20): fails the check
    d.observe(600.0, [BusObservation("bus_000", 0.19, BusState.IDLE, location="A")])
    return d.control(600.0), d


def test_a_bus_failing_the_check_at_its_charger_holds_and_charges_only_with_the_rule():
    cmds, d = dispatcher_at_departure(hold=True)
    assert [type(c) for c in cmds] == [StartCharging] and "hold t0" in cmds[0].reason
    assert d.queue["bus_000"] == ["t0"]  # the trip stays with its bus while it charges
    cmds, d = dispatcher_at_departure(hold=False)  # without it: no bus in the re-plan, cancelled
    assert [c.trip_id for c in cmds if isinstance(c, CancelTrip)] == ["t0"] and d.queue["bus_000"] == []
    assert not any(isinstance(c, StartTrip) for c in cmds)


def test_a_held_trip_takes_the_plug_from_a_bus_charging_without_work():
    """One plug at A, held by bus_001 on a charging request (it arrived 10 s ago, too late for
    t0, and has no trip in the horizon): the bus held for t0 gets the plug."""
    trips = [("t0", 600.0, 2400.0, "A", "B", 20.0), ("t1", 9000.0, 10800.0, "A", "B", 20.0)]
    inst = two_terminal_instance(trips, n_buses=2, depot_time_s=0.0, chargers=(Charger("cA", "A", RATE_W),))
    d = DynamicDispatcher(inst, None, DynamicConfig(hold_to_charge=True))
    short = BusObservation("bus_000", 0.19, BusState.IDLE, location="A")
    full = BusObservation("bus_001", 0.70, BusState.CHARGING, location="A", charger_id="cA",
                          last_trip_id="t_earlier", last_trip_arrival_s=590.0)
    d.observe(600.0, [short, full])
    cmds = d.control(600.0)
    stops = [c.bus_id for c in cmds if isinstance(c, StopCharging)]
    starts = [c.bus_id for c in cmds if isinstance(c, StartCharging)]
    assert stops == ["bus_001"] and starts == ["bus_000"]
    assert cmds.index(next(c for c in cmds if isinstance(c, StopCharging))) < cmds.index(
        next(c for c in cmds if isinstance(c, StartCharging)))  # the plug is freed first


def test_two_held_trips_take_one_plug_once():
    """Two buses held at one plug in the same step: the plug is taken from the bus charging
    without work once and given to one of them; the other is handed to the re-plan. (Before, each
    held bus stopped the same bus again and asked for the plug: the ledger refused the second
    start, 18 and 24 refusals on round 20's hold walks.)"""
    trips = [("t0", 600.0, 2400.0, "A", "B", 20.0), ("t1", 600.0, 2400.0, "A", "B", 20.0),
             ("t2", 9000.0, 10800.0, "A", "B", 20.0)]
    inst = two_terminal_instance(trips, n_buses=3, depot_time_s=0.0, chargers=(Charger("cA", "A", RATE_W),))
    d = DynamicDispatcher(inst, None, DynamicConfig(hold_to_charge=True))
    short = [BusObservation(b, soc, BusState.IDLE, location="A") for b, soc in (("bus_000", 0.19), ("bus_001", 0.18))]
    full = BusObservation("bus_002", 0.70, BusState.CHARGING, location="A", charger_id="cA",
                          last_trip_id="t_earlier", last_trip_arrival_s=590.0)
    d.observe(600.0, [*short, full])
    d.queue.update(bus_000=["t0"], bus_001=["t1"], bus_002=[])  # both trips held by their buses
    d.last_replan, d.force = 600.0, False                          # no re-plan in this step
    cmds = d.control(600.0)
    assert [c.bus_id for c in cmds if isinstance(c, StopCharging)] == ["bus_002"]
    assert [c.bus_id for c in cmds if isinstance(c, StartCharging)] == ["bus_001"]  # the lower SOC first
    assert d.force  # bus_000 found no plug: the re-plan looks for another bus


def test_the_hold_key_is_a_scenario_key_left_out_of_run_ids_at_its_default():
    sc = default_scenario()
    assert "hold_to_charge" not in sc.to_dict()["dynamic"]
    on = sc.replace(**{"dynamic.hold_to_charge": True})
    assert on.dynamic.hold_to_charge is True and on.to_dict()["dynamic"]["hold_to_charge"] is True
