import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from scheduler.dynamic import DynamicDispatcher
from scheduler.ledger import LedgerRules
from scheduler.metrics import SUMMARY_KEYS
from scheduler.plan import StaticPlanConfig
from scheduler.replay import ReplayConfig, replay
from scheduler.static_dispatch import StaticDispatcher
from scheduler.static_plan import plan_static
from scheduler.synthetic import synthetic_instance
from scheduler.traffic import TrafficScenario


def small_day(seed=0, n_spares=2, n_buses=12):
    return synthetic_instance(n_lines=2, start_s=6 * 3600, end_s=11 * 3600, headway_s=1200, n_buses=n_buses,
                              n_spares=n_spares, terminal_points=1, seed=seed)


def check_invariants(inst, res):
    pt = res.per_trip
    assert res.rejected == []  # every command was valid: no double-booked bus, no busy plug
    assert set(pt["status"]) <= {"served", "cancelled", "stranded"}
    assert len(pt) == len(inst.timetable)
    assert pt.loc[pt.status == "served", "departure_delay_s"].min() >= 0
    for c in inst.chargers:
        assert res.max_plugs_in_use[c.charger_id] <= c.points
    assert res.soc_series["soc"].between(0.0, 1.0).all()
    # a bus never drives two trips at once
    for _, g in pt[pt.status == "served"].groupby("bus_id"):
        g = g.sort_values("actual_departure_s")
        assert (g["actual_departure_s"].to_numpy()[1:] >= g["actual_arrival_s"].to_numpy()[:-1]).all()
    assert set(res.summary) == set(SUMMARY_KEYS)
    # the replay has no plant: no chemistry to value the end state on (not a silent 0)
    assert np.isnan(res.summary["chemical_energy_change_kwh"]) and np.isnan(res.summary["net_charging_cost_chemical_eur"])


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 1000), st.sampled_from(["free", "normal", "heavy"]), st.booleans())
def test_replay_invariants_for_both_dispatchers(seed, traffic, dynamic):
    inst = small_day(seed, n_buses=9)  # fewer buses than blocks: cancellations and spares get exercised
    plan = plan_static(inst, StaticPlanConfig(), "heuristic")
    d = DynamicDispatcher(inst, plan) if dynamic else StaticDispatcher(plan, inst)
    res = replay(inst, d, seed=seed, traffic=traffic, config=ReplayConfig(dt_s=15.0))
    check_invariants(inst, res)
    s = res.summary
    assert s["trips_served"] + s["trips_cancelled"] + (res.per_trip.status == "stranded").sum() == s["trips_planned"]


def test_same_seed_same_day_and_prediction_error_shrinks():
    inst = small_day()
    plan = plan_static(inst, StaticPlanConfig(), "heuristic")
    a = replay(inst, StaticDispatcher(plan, inst), seed=3, traffic="normal")
    b = replay(inst, StaticDispatcher(plan, inst), seed=3, traffic="normal")
    assert a.per_trip.equals(b.per_trip)
    # errors shrink linearly from |eps| to 0, so the trip-mean error is about half the start error
    pt = a.per_trip[a.per_trip.status == "served"]
    start_err = 100 * (pt.predicted_energy_at_start_kwh - pt.actual_energy_kwh).abs() / pt.actual_energy_kwh
    assert (pt.wape_percent <= start_err + 1e-6).all()
    assert 0 < a.summary["wape_mean_percent"] < 8.0


def test_free_traffic_static_plan_runs_on_time():
    inst = small_day()
    plan = plan_static(inst, StaticPlanConfig(), "milp")
    assert plan.fleet_size <= inst.fleet.n_buses
    free = TrafficScenario("flat", 1.0, 1.0, 0.0, 0.0)
    res = replay(inst, StaticDispatcher(plan, inst), seed=0, traffic=free, config=ReplayConfig(dt_s=10.0))
    s = res.summary
    assert s["trips_served"] == s["trips_planned"]
    assert s["late_departures_1min"] == 0 and s["stranded_buses"] == 0 and s["spares_used"] == 0
    assert s["buses_used"] == plan.fleet_size
    # energy balance: charged - driven = final - initial stored energy
    C_kwh = 288.0
    final = res.soc_series.groupby("bus_id")["soc"].last()
    assert math.isclose(s["energy_charged_kwh"] - s["energy_driven_kwh"], ((final - 0.95) * C_kwh).sum(), rel_tol=0,
                        abs_tol=2.0)


def test_dynamic_beats_static_as_planned_when_trips_cost_more_than_planned():
    # one line, 30 kWh planned per trip, no terminal chargers and no depot window in the turns:
    # the static plan (margin 1.0) runs buses down to the reserve; real trips cost 40 % more.
    inst = synthetic_instance(n_lines=1, start_s=5 * 3600, end_s=23 * 3600, headway_s=1200, kwh_per_km=2.5,
                              n_buses=20, n_spares=3, terminal_charger_w=None, seed=0)
    plan = plan_static(inst, StaticPlanConfig(safety_margin=1.0), "heuristic")
    assert plan.fleet_size <= inst.fleet.n_buses
    costly = TrafficScenario("costly", duration_factor=1.0, energy_factor=1.4, duration_sigma=0.0,
                             energy_sigma=0.0)
    cfg = ReplayConfig(dt_s=15.0)
    as_planned = replay(inst, StaticDispatcher(plan, inst, policy="as_planned"), seed=7, traffic=costly,
                        config=cfg, rules=LedgerRules.of(inst, charge_when_waiting=False)).summary
    competent = replay(inst, StaticDispatcher(plan, inst), seed=7, traffic=costly, config=cfg).summary
    dy_res = replay(inst, DynamicDispatcher(inst, plan), seed=7, traffic=costly, config=cfg)
    dy = dy_res.summary
    assert as_planned["stranded_buses"] >= 1  # the plan as it stands provably fails on this day
    # the operator's rules (charge while waiting, block swaps to the fullest idle bus) rescue it
    assert competent["stranded_buses"] == 0 and competent["trips_served"] > as_planned["trips_served"]
    assert dy["stranded_buses"] == 0
    assert dy["bus_minutes_below_reserve"] <= as_planned["bus_minutes_below_reserve"]
    assert dy["trips_served"] >= competent["trips_served"]
    assert dy_res.rejected == []
