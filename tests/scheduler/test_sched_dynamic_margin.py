"""The dynamic dispatcher's energy margin: fixed, or following each line's spread of trip energy."""

import math

import pandas as pd
import pytest

from ebus.glossary import J_PER_KWH
from ecp.errors import InputError
from scenarios.config import default_scenario
from scheduler.dynamic import DynamicConfig, DynamicDispatcher
from scheduler.protocol import BusObservation, BusState
from tests.scheduler.sched_helpers import two_terminal_instance

RATIOS = [1.0, 1.2, 0.9, 1.1]  # actual / planned energy of four completed trips of line L


def learned(config: DynamicConfig, ratios: list[float]) -> DynamicDispatcher:
    """A dispatcher that has observed trips t0.. of line L complete with these energy ratios."""
    trips = [(f"t{k}", 3600.0 * k, 3600.0 * k + 1800.0, "A", "B", 20.0) for k in range(len(ratios) + 1)]
    d = DynamicDispatcher(two_terminal_instance(trips, n_buses=2), None, config)
    for k, r in enumerate(ratios):
        end_s = 3600.0 * k + 1800.0
        d.observe(end_s, [BusObservation("bus_001", 0.8, BusState.IDLE, location="B", last_trip_id=f"t{k}",
                                         last_trip_energy_j=r * 20.0 * J_PER_KWH, last_trip_arrival_s=end_s)])
    return d


def estimate_kwh(d: DynamicDispatcher) -> float:
    ratio_e, _ = d._ratios()
    return d.energy_estimate(len(d.line) - 1, ratio_e) / J_PER_KWH  # the last trip: not yet driven


def test_the_spread_margin_is_the_ewm_mean_plus_z_ewm_standard_deviations():
    cfg = DynamicConfig(margin_rule="spread", spread_z=1.5, ema_alpha=0.3)
    ewm = pd.Series(RATIOS).ewm(alpha=0.3, adjust=False)  # an independent reference: pandas
    mean, var = ewm.mean().iloc[-1], ewm.var(bias=True).iloc[-1]
    assert estimate_kwh(learned(cfg, RATIOS)) == pytest.approx(20.0 * (mean + 1.5 * math.sqrt(var)), rel=1e-12)
    # a line whose trips scatter more gets the wider margin; the fixed rule ignores the scatter
    wide = [1.0, 1.4, 0.7, 1.1]
    assert estimate_kwh(learned(cfg, wide)) > estimate_kwh(learned(cfg, RATIOS))
    fixed = DynamicConfig(ema_alpha=0.3)
    assert estimate_kwh(learned(fixed, RATIOS)) == pytest.approx(20.0 * mean * 1.05, rel=1e-12)


def test_the_spread_margin_falls_back_to_the_fixed_one_until_a_line_has_two_trips():
    spread = DynamicConfig(margin_rule="spread")
    for n in (0, 1):
        assert estimate_kwh(learned(spread, RATIOS[:n])) == estimate_kwh(learned(DynamicConfig(), RATIOS[:n]))
    assert estimate_kwh(learned(DynamicConfig(), [])) == pytest.approx(20.0 * 1.05)


def test_the_margin_rule_is_a_scenario_key_left_out_of_run_ids_at_its_default():
    sc = default_scenario()
    assert "margin_rule" not in sc.to_dict()["dynamic"]  # run ids of stored results stay valid
    on = sc.replace(**{"dynamic.margin_rule": "spread", "dynamic.spread_z": 2.0})
    assert on.to_dict()["dynamic"]["margin_rule"] == "spread"
    assert on.dynamic.spread_z == 2.0
    with pytest.raises(InputError, match="margin_rule"):
        sc.replace(**{"dynamic.margin_rule": "wide"})
    with pytest.raises(InputError, match="spread_z"):
        sc.replace(**{"dynamic.spread_z": -1.0})


def test_the_ratio_floor_keeps_a_trip_at_its_planned_energy_when_trips_come_in_lower():
    """Trips that used 80-90 % of their planned energy (a history plan's P95) teach a ratio below
    1; ``min_energy_ratio`` = 1 plans the next one on no less than its planned energy."""
    low = [0.8, 0.9, 0.85]
    ewm = pd.Series(low).ewm(alpha=0.3, adjust=False).mean().iloc[-1]
    assert estimate_kwh(learned(DynamicConfig(ema_alpha=0.3), low)) == pytest.approx(20.0 * ewm * 1.05, rel=1e-12)
    floored = DynamicConfig(ema_alpha=0.3, min_energy_ratio=1.0)
    assert estimate_kwh(learned(floored, low)) == pytest.approx(20.0 * 1.05, rel=1e-12)
    # a floor below the learned ratio changes nothing; above-plan trips are not capped
    assert estimate_kwh(learned(floored, RATIOS)) == estimate_kwh(learned(DynamicConfig(ema_alpha=0.3), RATIOS))
    spread = DynamicConfig(ema_alpha=0.3, margin_rule="spread", spread_z=1.0, min_energy_ratio=1.0)
    var = pd.Series(low).ewm(alpha=0.3, adjust=False).var(bias=True).iloc[-1]
    assert estimate_kwh(learned(spread, low)) == pytest.approx(20.0 * (1.0 + math.sqrt(var)), rel=1e-12)


def test_the_ratio_floor_is_a_scenario_key_left_out_of_run_ids_at_its_default():
    sc = default_scenario()
    assert "min_energy_ratio" not in sc.to_dict()["dynamic"]
    assert sc.replace(**{"dynamic.min_energy_ratio": 1.0}).to_dict()["dynamic"]["min_energy_ratio"] == 1.0
    with pytest.raises(InputError, match="min_energy_ratio"):
        sc.replace(**{"dynamic.min_energy_ratio": -0.5})


def test_a_bus_on_its_way_is_budgeted_in_soc_units_from_the_ecps_terminal_prediction():
    """The on-line ECP predicts terminal energy (U x I); the dispatcher budgets SOC x capacity, so
    it scales a bus's predicted remaining energy by what the SOC fell per terminal joule on the
    trips completed so far (1.05 here), and by 1 before the first."""
    trips = [("t0", 0.0, 1800.0, "A", "B", 20.0), ("t1", 3600.0, 5400.0, "A", "B", 20.0)]
    d = DynamicDispatcher(two_terminal_instance(trips, n_buses=2), None, DynamicConfig())
    capacity_j = d.instance.fleet.battery.capacity_j
    on_trip = BusObservation("bus_000", 0.6, BusState.ON_TRIP, destination="B", trip_id="t1",
                             predicted_trip_energy_j=24.0 * J_PER_KWH, energy_used_j=8.0 * J_PER_KWH)

    def energy_kwh() -> float:
        ratio_e, ratio_d = d._ratios()
        return d.fleet_state(3700.0, ratio_e, ratio_d).energy_j[d.bus_index["bus_000"]] / J_PER_KWH

    d.observe(3700.0, [on_trip])
    assert energy_kwh() == pytest.approx(0.6 * capacity_j / J_PER_KWH - 16.0, rel=1e-12)
    d.observe(3700.0, [on_trip, BusObservation("bus_001", 0.5, BusState.IDLE, location="B", last_trip_id="t0",
                                               last_trip_energy_j=21.0 * J_PER_KWH, last_trip_arrival_s=1800.0,
                                               last_trip_terminal_energy_j=20.0 * J_PER_KWH)])
    assert d.soc_per_terminal == pytest.approx(1.05, rel=1e-12)
    assert energy_kwh() == pytest.approx(0.6 * capacity_j / J_PER_KWH - 1.05 * 16.0, rel=1e-12)
    ratio_e, _ = d._ratios()  # the trip under way's ratio, in SOC units too, beats t0's 1.05
    assert ratio_e["L"] == pytest.approx(1.05 * 24.0 / 20.0, rel=1e-12)


@pytest.mark.parametrize("which", ["energy_and_arrival", "energy", "arrival"])
def test_on_trip_predictions_keeps_one_prediction_and_takes_the_other_as_without(which):
    """A bus half-way through t1 whose ECP says 10 kWh in all (far below the 20 kWh plan) and an
    arrival at 6000 s (the plan says 5400 s): each switch keeps its own prediction and takes the
    other one as the dispatcher without predictions does."""
    trips = [("t0", 0.0, 1800.0, "A", "B", 20.0), ("t1", 3600.0, 5400.0, "A", "B", 20.0)]
    on_trip = BusObservation("bus_000", 0.6, BusState.ON_TRIP, destination="B", trip_id="t1",
                             predicted_trip_energy_j=10.0 * J_PER_KWH, energy_used_j=4.0 * J_PER_KWH,
                             predicted_arrival_s=6000.0)

    def state(cfg: DynamicConfig) -> tuple[float, float, dict]:
        d = DynamicDispatcher(two_terminal_instance(trips, n_buses=2), None, cfg)
        d.observe(3600.0, [on_trip])
        ratio_e, ratio_d = d._ratios()
        fs = d.fleet_state(3700.0, ratio_e, ratio_d)
        k = d.bus_index["bus_000"]
        return fs.energy_j[k] / J_PER_KWH, fs.ready_s[k] - d.instance.min_turnaround_s, ratio_d

    with_e, with_arr, with_d = state(DynamicConfig())
    without_e, without_arr, without_d = state(DynamicConfig(use_predictions=False))
    e, arr, ratio_d = state(DynamicConfig(on_trip_predictions=which))
    assert (with_arr, with_d["L"]) == (6000.0, pytest.approx(2400.0 / 1800.0))  # the prediction's
    assert (without_arr, without_d) == (5400.0, {})  # the plan's, no learned ratio yet
    full_kwh = 0.6 * two_terminal_instance(trips, n_buses=2).fleet.battery.capacity_j / J_PER_KWH
    assert with_e == pytest.approx(full_kwh - (10.0 - 4.0), rel=1e-12)  # the ECP's 10 kWh less the 4 used
    assert without_e == pytest.approx(full_kwh - (20.0 * 1.05 - 4.0), rel=1e-12)  # the plan's 20 x margin
    assert e == (with_e if which != "arrival" else without_e)
    assert (arr, ratio_d) == ((with_arr, with_d) if which != "energy" else (without_arr, without_d))
    with pytest.raises(ValueError, match="on_trip_predictions"):
        DynamicConfig(on_trip_predictions="both")


def test_on_trip_predictions_is_a_scenario_key_left_out_of_run_ids_at_its_default():
    sc = default_scenario()
    assert "on_trip_predictions" not in sc.to_dict()["dynamic"]
    assert sc.replace(**{"dynamic.on_trip_predictions": "energy"}).to_dict()["dynamic"]["on_trip_predictions"] == "energy"
    with pytest.raises(InputError, match="on_trip_predictions"):
        sc.replace(**{"dynamic.on_trip_predictions": "both"})


def test_arrival_remaining_factor_scales_the_remaining_planned_time_where_no_arrival_is_predicted():
    """t1 started at 3600 s with 1800 s planned: at 3700 s its bus is taken to arrive at 5400 s;
    with the factor 0.5 after half of the 1700 s still planned; a predicted arrival is kept."""
    trips = [("t0", 0.0, 1800.0, "A", "B", 20.0), ("t1", 3600.0, 5400.0, "A", "B", 20.0)]
    on_trip = BusObservation("bus_000", 0.6, BusState.ON_TRIP, destination="B", trip_id="t1",
                             predicted_trip_energy_j=10.0 * J_PER_KWH, energy_used_j=4.0 * J_PER_KWH,
                             predicted_arrival_s=6000.0)

    def arrival_s(cfg: DynamicConfig) -> float:
        d = DynamicDispatcher(two_terminal_instance(trips, n_buses=2), None, cfg)
        d.observe(3600.0, [on_trip])
        ratio_e, ratio_d = d._ratios()
        return d.fleet_state(3700.0, ratio_e, ratio_d).ready_s[d.bus_index["bus_000"]] - d.instance.min_turnaround_s

    assert arrival_s(DynamicConfig(use_predictions=False)) == 5400.0
    assert arrival_s(DynamicConfig(use_predictions=False, arrival_remaining_factor=0.5)) == 3700.0 + 0.5 * 1700.0
    assert arrival_s(DynamicConfig(on_trip_predictions="energy", arrival_remaining_factor=0.25)) == 3700.0 + 0.25 * 1700.0
    assert arrival_s(DynamicConfig(arrival_remaining_factor=0.5)) == 6000.0  # the prediction is taken
    for bad in (0.0, 2.5):
        with pytest.raises(ValueError, match="arrival_remaining_factor"):
            DynamicConfig(arrival_remaining_factor=bad)
    sc = default_scenario()
    assert "arrival_remaining_factor" not in sc.to_dict()["dynamic"]
    with pytest.raises(InputError, match="arrival_remaining_factor"):
        sc.replace(**{"dynamic.arrival_remaining_factor": -1.0})
