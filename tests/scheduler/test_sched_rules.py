"""The same rules for every dispatcher, enforced by the ledger; decisions and end state recorded."""
import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from ebus.glossary import J_PER_KWH
from scheduler.dynamic import DynamicConfig, DynamicDispatcher
from scheduler.ledger import DECISION_COLUMNS, FleetLedger, LedgerRules
from scheduler.model import BatterySpec, Charger
from scheduler.plan import StaticPlanConfig
from scheduler.protocol import BusState, StartCharging, StartTrip
from scheduler.replay import ReplayConfig, replay
from scheduler.static_dispatch import StaticDispatcher
from scheduler.static_plan import plan_static
from scheduler.synthetic import synthetic_instance
from scheduler.traffic import TrafficScenario
from tests.scheduler.sched_helpers import two_terminal_instance


def layovers(per_trip: pd.DataFrame) -> np.ndarray:
    """Departure minus the same bus's previous arrival, over all served trips [s]."""
    served = per_trip[per_trip.status == "served"].sort_values("actual_departure_s")
    gaps = [g["actual_departure_s"].to_numpy()[1:] - g["actual_arrival_s"].to_numpy()[:-1]
            for _, g in served.groupby("bus_id")]
    return np.concatenate(gaps) if gaps else np.array([])


def dispatchers(inst, plan):
    return {"static": StaticDispatcher(plan, inst),
            "static_as_planned": StaticDispatcher(plan, inst, policy="as_planned"),
            "dynamic": DynamicDispatcher(inst, plan),
            "dynamic_no_predictions": DynamicDispatcher(inst, plan, DynamicConfig(use_predictions=False)),
            "dynamic_spread_margin": DynamicDispatcher(inst, plan, DynamicConfig(margin_rule="spread"))}


@pytest.mark.parametrize("traffic", ["normal", "heavy"])
def test_no_served_trip_departs_within_the_minimum_turnaround_in_any_mode(traffic):
    # fewer buses than blocks and slow traffic: buses arrive late, and a dispatcher that ignored
    # the layover would send them straight out again
    inst = synthetic_instance(n_lines=2, start_s=6 * 3600, end_s=11 * 3600, headway_s=900, n_buses=8,
                              n_spares=1, terminal_points=1, seed=4)
    plan = plan_static(inst, StaticPlanConfig(), "heuristic")
    slow = TrafficScenario("slow", duration_factor=1.25, energy_factor=1.1, duration_sigma=0.15,
                           energy_sigma=0.1) if traffic == "heavy" else traffic
    for mode, d in dispatchers(inst, plan).items():
        res = replay(inst, d, seed=11, traffic=slow, config=ReplayConfig(dt_s=15.0))
        gaps = layovers(res.per_trip)
        assert len(gaps) > 10, mode
        assert gaps.min() >= inst.min_turnaround_s - 1e-6, mode
        assert res.summary["layover_violations"] == 0, mode
        assert res.rejected == [], (mode, res.rejected[:3])  # no dispatcher even asks to break a rule


def test_the_ledger_refuses_a_start_below_reserve_or_within_the_turnaround():
    inst = two_terminal_instance([("t1", 0, 1000, "A", "B", 20), ("t2", 1100, 2000, "B", "A", 20),
                                  ("t3", 1200, 2000, "B", "A", 20)], n_buses=2, depot_time_s=0.0)
    ledger = FleetLedger(inst, initial_soc=[0.9, 0.15])
    a, b = ledger.buses
    a.location = b.location = "A"
    assert ledger.apply(StartTrip(a.bus_id, "t1"), 0.0) is None
    ledger.trip_done(a, 1000.0, 20 * J_PER_KWH)
    why = ledger.apply(StartTrip(a.bus_id, "t2", "test"), 1100.0)
    assert why is not None and why.startswith("turnaround")
    assert ledger.apply(StartTrip(a.bus_id, "t2"), 1300.0) is None  # 300 s after its arrival
    b.location = "B"
    why = ledger.apply(StartTrip(b.bus_id, "t3"), 1300.0)
    assert why is not None and "reserve" in why
    dec = ledger.tables("test", 0, "none").decisions
    assert tuple(dec.columns[1:]) == DECISION_COLUMNS
    assert list(dec["accepted"]) == [True, False, True, False]
    assert dec.loc[1, "reason"] == "test" and dec.loc[1, "refused_because"].startswith("turnaround")


def test_waiting_buses_charge_and_a_dispatcher_takes_the_plug_over():
    inst = two_terminal_instance([("t1", 3600, 4600, "A", "B", 20)], n_buses=3, depot_time_s=0.0,
                                 chargers=(Charger("cA", "A", 150e3, points=1),))
    ledger = FleetLedger(inst, initial_soc=[0.5, 0.4, 0.6])
    for x in ledger.buses:
        x.location = "A"
    obs = ledger.observe(0.0, None)
    # the emptiest bus gets the only plug, by the shared waiting rule
    assert [o.state for o in obs] == [BusState.IDLE, BusState.CHARGING, BusState.IDLE]
    assert obs[1].auto_charging
    assert ledger.apply(StartCharging("bus_002", "cA", 0.95), 10.0) is None
    assert ledger.by_id["bus_002"].state == BusState.CHARGING and not ledger.by_id["bus_002"].auto
    assert ledger.by_id["bus_001"].state == BusState.IDLE
    off = FleetLedger(inst, initial_soc=0.5, rules=LedgerRules.of(inst, charge_when_waiting=False))
    for x in off.buses:
        x.location = "A"
    assert all(o.state == BusState.IDLE for o in off.observe(0.0, None))


def test_decisions_and_end_state_of_a_replayed_day():
    inst = synthetic_instance(n_lines=2, start_s=6 * 3600, end_s=10 * 3600, headway_s=1200, n_buses=10,
                              n_spares=1, terminal_points=1, battery=BatterySpec(capacity_j=150 * J_PER_KWH),
                              seed=2)
    plan = plan_static(inst, StaticPlanConfig(), "heuristic")
    for mode, d in dispatchers(inst, plan).items():
        res = replay(inst, d, seed=3, traffic="normal", config=ReplayConfig(dt_s=15.0))
        # one row per command the dispatcher gave, with its reason and planned energy
        assert len(res.decisions) == len(d.record().decisions) > 0
        starts = res.decisions[res.decisions.command == "StartTrip"]
        assert starts["accepted"].all() and (starts["reason"] != "").all()
        assert (starts["predicted_energy_kwh"] > 0).all() and starts["predicted_arrival_s"].notna().all()
        s = res.summary
        # the replay changes stored energy only by driving and charging
        assert math.isclose(s["stored_energy_change_kwh"], s["energy_charged_kwh"] - s["energy_driven_kwh"],
                            abs_tol=0.5), mode
        v = s["stored_energy_value_eur_per_kwh"]
        assert math.isclose(s["net_charging_cost_eur"],
                            s["charging_cost_eur"] - s["stored_energy_change_kwh"] * v, abs_tol=1e-6)
        assert math.isclose(s["end_stored_energy_kwh"], res.per_bus["end_soc"].sum() * 150, rel_tol=1e-9)


@pytest.mark.parametrize("mode", ["static", "dynamic"])
def test_after_service_every_bus_pulls_in_once_and_charges_only_at_the_depot(mode):
    # the depot has no charger; the terminals do: a policy that charged idle buses at the
    # nearest charger after service sent them back and forth until they stranded (found in SUMO)
    inst = synthetic_instance(n_lines=1, start_s=6 * 3600.0, end_s=8 * 3600.0, n_buses=6, n_spares=1, seed=2)
    inst = dataclasses.replace(inst, chargers=tuple(c for c in inst.chargers if c.location != "depot"))
    plan = plan_static(inst, StaticPlanConfig(method="heuristic"))
    day = replay(inst, dispatchers(inst, plan)[mode], seed=1)
    assert day.summary["stranded_buses"] == 0
    last_dep = float(day.per_trip.actual_departure_s.max())
    after = day.decisions[(day.decisions.time_s > last_dep) & day.decisions.accepted]
    moves = after[after.command.isin(["Deadhead", "CallSpare"])]
    assert (moves.groupby("bus_id").size() <= 1).all(), moves
    assert not after.command.eq("StartCharging").any(), after
    used = set(day.per_trip.bus_id.dropna())
    # every bus that served a trip ended the day standing at the depot
    end = day.soc_series[day.soc_series.time_s == day.soc_series.time_s.max()]
    assert set(end[end.bus_id.isin(used)].state) <= {"idle"}
    assert len(moves) >= 4 and (moves.reason == "pull-in").all()


def test_a_dispatcher_learns_what_a_trip_took_from_the_soc_not_the_terminal_energy():
    """In SUMO the pack's SOC falls 4-5 % more than the energy at its terminals; the dispatchers
    budget SOC x capacity, so the ledger reports the SOC drop as the last trip's energy."""
    inst = two_terminal_instance([("t1", 0, 1000, "A", "B", 20)], n_buses=1, depot_time_s=0.0)
    ledger = FleetLedger(inst, initial_soc=0.9)
    (a,) = ledger.buses
    a.location = "A"
    assert ledger.apply(StartTrip(a.bus_id, "t1"), 0.0) is None
    capacity_j = inst.fleet.battery.capacity_j
    ledger.set_soc(a, 0.9 - 1.05 * 20 * J_PER_KWH / capacity_j)  # the pack lost 5 % more than its terminals gave
    ledger.trip_done(a, 1000.0, 20 * J_PER_KWH)
    (o,) = ledger.observe(1000.0, None)
    assert o.last_trip_energy_j == pytest.approx(1.05 * 20 * J_PER_KWH, rel=1e-9)
    assert o.last_trip_terminal_energy_j == pytest.approx(20 * J_PER_KWH, rel=1e-12)  # what the ECP predicts
    served = ledger.tables("test", 0, "none").per_trip
    assert served.loc[0, "actual_energy_kwh"] == pytest.approx(20.0)  # the trip table keeps the terminal energy
