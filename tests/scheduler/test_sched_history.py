"""Planning from a history of ordinary days (replayed here; the SUMO driver is scenarios/planning_history.py)."""
import dataclasses

import numpy as np
import pandas as pd
import pytest

from ebus.glossary import J_PER_KWH
from ecp.errors import InputError
from scheduler.history import (PlanningHistory, band_table, parked_power_from_soc, plan_config_with_history,
                               planning_instance, trips_from_day)
from scheduler.ledger import LedgerRules
from scheduler.plan import StaticPlanConfig, planning_energy
from scheduler.replay import ReplayConfig, replay
from scheduler.static_dispatch import StaticDispatcher
from scheduler.static_plan import plan_static
from scheduler.synthetic import synthetic_instance


def test_band_percentiles_and_parked_draw():
    trips = pd.DataFrame({"line_id": ["A"] * 5 + ["A"] * 2,
                          "planned_departure_s": [3600.0 * 6 + 60 * k for k in range(5)] + [3600.0 * 7] * 2,
                          "running_time_s": [100.0, 200.0, 300.0, 400.0, 500.0, 1000.0, 2000.0],
                          "battery_energy_j": [1.0, 2.0, 3.0, 4.0, 5.0, 10.0, 20.0]})
    h = PlanningHistory(trips, 0.0, (7,))
    b = band_table(h, 50.0, 100.0)
    assert b["band_start_s"].tolist() == [6 * 3600.0, 7 * 3600.0]
    assert b["running_time_s"].tolist() == [300.0, 1500.0] and b["battery_energy_j"].tolist() == [5.0, 20.0]
    soc = pd.DataFrame({"bus_id": ["b"] * 4, "time_s": [0.0, 60.0, 120.0, 180.0],
                        "soc": [0.5, 0.49, 0.6, 0.59], "state": ["idle", "idle", "charging", "idle"]})
    # only the idle-idle step counts: 1 % of 100 J over 60 s
    assert parked_power_from_soc(soc, 100.0) == pytest.approx(1.0 / 60.0)
    # the layover draw: only the samples within layover_s after a trip (idle since the start: out)
    soc = pd.DataFrame({"bus_id": ["b"] * 6, "time_s": [0.0, 60.0, 120.0, 180.0, 240.0, 300.0],
                        "soc": [0.5, 0.49, 0.40, 0.38, 0.36, 0.359],
                        "state": ["idle", "idle", "on_trip", "idle", "idle", "idle"]})
    assert parked_power_from_soc(soc, 100.0, layover_s=60.0) == pytest.approx(2.0 / 60.0)
    with pytest.raises(InputError, match="seed 7"):
        h.check_disjoint([1, 7])


def test_a_plan_from_replayed_history_serves_the_day_the_ecp_plan_does_not():
    inst = synthetic_instance(n_lines=1, start_s=5 * 3600, end_s=14 * 3600, headway_s=1200, kwh_per_km=2.5,
                              n_buses=20, n_spares=0, terminal_charger_w=None, seed=0)
    cfg = StaticPlanConfig(safety_margin=1.0, energy_source="ecp")  # the ECP's plan to compare with
    plan = plan_static(inst, cfg, "heuristic")
    days = [replay(inst, StaticDispatcher(plan, inst), seed=s, traffic="heavy", config=ReplayConfig(dt_s=15.0))
            for s in (101, 102, 103)]
    h = PlanningHistory(pd.concat([trips_from_day(d.per_trip) for d in days]), 0.0, (101, 102, 103))
    h.check_disjoint([1])
    hcfg = dataclasses.replace(cfg, energy_source="history")
    hinst = planning_instance(inst, hcfg, h)
    assert np.all(hinst.timetable.column("planned_energy_j") > inst.timetable.column("planned_energy_j"))
    hplan = plan_static(hinst, hcfg, "heuristic")
    assert hplan.fleet_size > plan.fleet_size
    off = LedgerRules.of(inst, charge_when_waiting=False)
    # the truth of the evaluated day comes from the original instance; only the plan differs
    res = {name: replay(inst, StaticDispatcher(p, inst, policy="as_planned"), seed=1, traffic="heavy",
                        config=ReplayConfig(dt_s=15.0), rules=off).summary
           for name, p in (("ecp", plan), ("history", hplan))}
    assert res["ecp"]["stranded_buses"] >= 1
    assert res["history"]["stranded_buses"] == 0
    assert res["history"]["trips_served"] == res["history"]["trips_planned"]
    assert planning_instance(inst, cfg, None) is inst  # energy_source "ecp" keeps the scenario's values
    with pytest.raises(InputError, match="no planning history"):
        planning_instance(inst, hcfg, None)


def test_a_history_plan_takes_the_percentile_as_its_margin():
    """The P95 energy is the plan's margin: the ECP's safety factor is not applied on top."""
    inst = synthetic_instance(n_lines=1, start_s=5 * 3600, end_s=9 * 3600, headway_s=1200, kwh_per_km=2.0,
                              n_buses=10, n_spares=0, seed=0)
    trips = pd.DataFrame({"line_id": [t.line_id for t in inst.timetable.trips],
                          "planned_departure_s": inst.timetable.column("departure_s").astype(float),
                          "running_time_s": 1.2 * (inst.timetable.column("arrival_s") - inst.timetable.column("departure_s")),
                          "battery_energy_j": 1.3 * inst.timetable.column("planned_energy_j")})
    h = PlanningHistory(trips, 2000.0, (101,))
    hcfg = StaticPlanConfig(safety_margin=1.15, energy_source="history")
    cfg = plan_config_with_history(hcfg, h)
    assert cfg.safety_margin == 1.0 and cfg.parked_power_w == 2000.0
    hinst = planning_instance(inst, cfg, h)
    plan = plan_static(hinst, cfg, "heuristic")
    assert plan.safety_margin == 1.0
    np.testing.assert_allclose(planning_energy(hinst, plan.safety_margin), hinst.timetable.column("planned_energy_j"))
    # a parked draw set in the scenario stays; the ECP's plan keeps its factor
    assert plan_config_with_history(dataclasses.replace(hcfg, parked_power_w=500.0), h).parked_power_w == 500.0
    ecp = dataclasses.replace(hcfg, energy_source="ecp")
    assert plan_config_with_history(ecp, h) is ecp and plan_config_with_history(hcfg, None) is hcfg


def test_a_history_trip_takes_its_soc_drop_when_the_capacity_is_known():
    day = pd.DataFrame({"line_id": ["L", "L"], "status": ["served", "served"], "drove_whole_route": [True, False],
                        "planned_departure_s": [0.0, 600.0], "actual_departure_s": [10.0, 610.0],
                        "actual_arrival_s": [910.0, 1500.0], "energy_battery_true_kwh": [20.0, 20.0],
                        "soc_at_departure": [0.9, 0.7], "soc_at_arrival": [0.69, 0.5]})
    capacity_j = 100 * J_PER_KWH
    soc = trips_from_day(day, capacity_j)
    assert len(soc) == 1 and soc["battery_energy_j"].iloc[0] == pytest.approx(21.0 * J_PER_KWH)
    assert soc["running_time_s"].iloc[0] == 900.0
    assert trips_from_day(day)["battery_energy_j"].iloc[0] == pytest.approx(20.0 * J_PER_KWH)  # no capacity: terminals
