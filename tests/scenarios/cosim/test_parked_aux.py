"""The parked-bus auxiliary rule ([parked], scheduler.parked) in the plant and in a real SUMO day."""
import dataclasses

import numpy as np
import pytest

from ebus.glossary import J_PER_KWH
from scenarios.app import prepare, run_mode
from scenarios.config import default_scenario
from scenarios.plant import FleetDistributions, SumoState, draw_fleet
from scenarios.plant.fleet import cabin_rewarm_energy_j
from scenarios.plant.plant import Plant
from scheduler.parked import ParkedAuxRule


def _standing(n):
    z = np.zeros(n)
    return SumoState(z, z, z, z, z, np.zeros(n, bool), np.zeros(n, bool))


def test_plant_off_draws_standby_and_the_cabin_cools_then_costs_its_rewarm():
    dist = FleetDistributions(ambient_temperature_c=-10.0, aux_scale=(1.0, 1.0))
    plant = Plant(draw_fleet(2, 3, dist), lambda x, y: (x, y), initial_soc=0.9)
    off = np.array([False, True])
    for _ in range(3600):  # one hour parked: bus 0 kept warm, bus 1 switched off
        _, truth = plant.step(1.0, _standing(2), None, off, 300.0)
    assert truth.aux_power_w[1] == pytest.approx(300.0)
    assert truth.aux_power_w[0] > 10e3  # heating at -10 C plus the base load
    assert plant.cabin_temperature_c[1] < -5.0 < 16.0 < plant.cabin_temperature_c[0]
    e_warm, e_off = truth.energy_j[0], truth.energy_j[1]
    assert e_off == pytest.approx(300.0 * 3600.0, rel=0.02)
    # switched on again, the cold cabin is brought back; the planner's rewarm energy bounds the
    # extra (the cold cabin also loses less heat while it warms up)
    before = truth.energy_j.copy()
    for _ in range(3600):
        _, truth = plant.step(1.0, _standing(2), None, np.array([False, False]), 300.0)
    extra = (truth.energy_j[1] - before[1]) - (truth.energy_j[0] - before[0])
    assert abs(plant.cabin_temperature_c[1] - plant.cabin_temperature_c[0]) < 0.5
    assert 0.2 * cabin_rewarm_energy_j(dist) < extra < cabin_rewarm_energy_j(dist)
    assert extra < e_warm - e_off  # switching off paid: the rewarm costs less than the hour warm


def test_planned_parked_energy_matches_the_rule():
    r = ParkedAuxRule()
    g = np.array([0.0, 300.0, 600.0, 3600.0])
    e = r.planned_energy_j(g, 11e3, rewarm_j=6 * J_PER_KWH)
    assert e[:3].tolist() == [0.0, 11e3 * 300, 11e3 * 600]
    assert e[3] == pytest.approx(11e3 * 600 + 300 * 3000 + 6 * J_PER_KWH)
    assert ParkedAuxRule("always_on").planned_energy_j(g, 11e3).tolist() == (11e3 * g).tolist()


@pytest.fixture(scope="module")
def short_day(tmp_path_factory):
    """The default morning's first three departures (06:00-06:05): 7 of the 10 buses stand all day."""
    prep = prepare(default_scenario().replace(**{"planning.energy_source": "ecp"}), until="06:06")  # no history to simulate
    return prep, run_mode("static", prep, tmp_path_factory.mktemp("parked"))


def test_a_real_day_parked_buses_follow_the_rule(short_day):
    prep, res = short_day
    soc = res.day.soc_series
    cap = prep.instance.fleet.battery.capacity_j
    drove = set(res.per_trip.loc[res.per_trip.status == "served", "bus_id"])
    assert len(drove) == 3
    t0, t1 = soc.time_s.min(), soc.time_s.max()
    assert t1 - t0 > 1800
    charged = set(soc.loc[soc.state == "charging", "bus_id"])  # plugged in: the charger feeds them
    idle = soc[~soc.bus_id.isin(drove | charged)]
    assert idle.bus_id.nunique() >= 3
    for bus, g in idle.groupby("bus_id"):
        g = g.sort_values("time_s")
        draw_w = (g.soc.iloc[0] - g.soc.iloc[-1]) * cap / (g.time_s.iloc[-1] - g.time_s.iloc[0])
        assert draw_w == pytest.approx(prep.wiring.plant.parked.standby_w, rel=0.05), bus  # not ~11 kW
    # a bus back from its trip: warm for the layover (keep_warm 10 min), then standby
    trips = res.per_trip[res.per_trip.status == "served"]
    arr = float(trips.actual_arrival_s.iloc[0])
    g = soc[(soc.bus_id == trips.bus_id.iloc[0]) & (soc.state == "idle")].set_index("time_s").soc
    g = g[g.index >= arr]
    layover = g[g.index <= arr + 540]
    parked = g[g.index >= arr + 660]
    if len(layover) > 2 and len(parked) > 2:
        warm_w = (layover.iloc[0] - layover.iloc[-1]) * cap / (layover.index[-1] - layover.index[0])
        off_w = (parked.iloc[0] - parked.iloc[-1]) * cap / (parked.index[-1] - parked.index[0])
        assert warm_w > 5e3 and off_w < 500.0


def test_the_parked_draw_is_booked_bus_by_bus(short_day):
    """``energy_parked_kwh``: what a bus's pack gave while it stood unplugged. A bus that stood
    the whole day drew the standby load and nothing else, its SOC drop to 5 %; a bus back from a
    trip kept warm for its layover, far more a minute; the summary is the buses' sum."""
    prep, res = short_day
    bus, soc = res.day.per_bus.set_index("bus_id"), res.day.soc_series
    standby_w = prep.wiring.plant.parked.standby_w
    drove = set(res.per_trip.loc[res.per_trip.status == "served", "bus_id"])
    charged = set(soc.loc[soc.state == "charging", "bus_id"])
    span_s = soc.time_s.max() - soc.time_s.min()
    stood = [b for b in bus.index if b not in drove | charged]
    assert len(stood) >= 3
    for b in stood:
        e_kwh = bus.loc[b, "energy_parked_kwh"]
        assert e_kwh == pytest.approx(standby_w * span_s / J_PER_KWH, rel=0.05), b
        drop_kwh = bus.loc[b, "start_stored_energy_kwh"] - bus.loc[b, "end_stored_energy_kwh"]
        # the SOC's drop also counts the pack's own losses (2 % here; 4-5 % on a trip, the
        # ledger's note in trip_done), so the booked terminal energy is a little below it
        assert 0.95 * drop_kwh < e_kwh <= drop_kwh, b
    for b in drove - charged:  # a warm layover after the trip: well above standby over the day
        assert bus.loc[b, "energy_parked_kwh"] > 2.0 * standby_w * span_s / J_PER_KWH, b
    assert res.summary["energy_parked_kwh"] == pytest.approx(bus.energy_parked_kwh.sum())


def test_a_days_energy_closes_on_the_packs_chemistry(short_day):
    """Every bus's chemical energy drop (the plant's OCV curve between its start and end SOC)
    is what it drove and stood on, less what the charger put into the pack (charged minus the
    auxiliaries it fed while plugged), plus the pack's internal losses: the split that traces a
    day's energy (docs/fair.md round 24). Without the losses, or with the plugged auxiliaries
    counted as stored, it does not close."""
    prep, res = short_day
    bus = res.day.per_bus
    battery = prep.wiring.plant.battery
    chem_kwh = (battery.stored_energy_j(bus.start_soc.to_numpy()) - battery.stored_energy_j(bus.end_soc.to_numpy())) / J_PER_KWH
    into_pack = bus.energy_charged_kwh - bus.energy_aux_plugged_kwh
    out_kwh = (bus.energy_driven_kwh + bus.energy_parked_kwh - into_pack + bus.energy_battery_loss_kwh).to_numpy()
    throughput = (bus.energy_driven_kwh + bus.energy_parked_kwh + bus.energy_charged_kwh).to_numpy()
    assert np.all(np.abs(chem_kwh - out_kwh) <= 1e-3 * throughput + 1e-3)
    plugged = bus.energy_charged_kwh.to_numpy() > 1.0
    assert plugged.sum() >= 2 and np.all(bus.energy_aux_plugged_kwh.to_numpy()[plugged] > 0.1)
    assert np.all(bus.energy_aux_plugged_kwh.to_numpy()[~plugged] == 0.0)
    assert np.all(bus.energy_battery_loss_kwh.to_numpy() > 0.0)  # every pack fed at least its standby
    for s in ("energy_aux_plugged_kwh", "energy_battery_loss_kwh"):
        assert res.summary[s] == pytest.approx(bus[s].sum())


def test_a_trips_battery_energy_is_its_traction_and_auxiliaries(short_day):
    """Per trip, the pack's terminal energy splits into the wheels' traction and the
    auxiliaries; the pack's own losses come on top; the cabin's temperature when it left is
    recorded (a bus that stood warm leaves near the 18 C set point, none below the ambient)."""
    prep, res = short_day
    t = res.per_trip[res.per_trip.status == "served"]
    assert len(t) == 3
    total = t.energy_traction_true_kwh + t.energy_aux_true_kwh
    assert np.allclose(t.energy_battery_true_kwh, total, rtol=1e-9, atol=1e-9)
    assert np.all(t.energy_aux_true_kwh > 0.2 * t.energy_battery_true_kwh)  # 0 C: heating is a large share
    assert np.all((t.energy_battery_loss_true_kwh > 0.005 * t.energy_battery_true_kwh)
                  & (t.energy_battery_loss_true_kwh < 0.1 * t.energy_battery_true_kwh))
    assert np.all((t.cabin_at_departure_c > -10.0) & (t.cabin_at_departure_c <= 18.5))


def test_the_end_state_valued_on_the_chemistry(short_day):
    """``net_charging_cost_chemical_eur`` values the change of what the cells hold (the plant's
    OCV curve between each bus's start and end SOC); ``net_charging_cost_eur`` the SOC x nominal
    capacity. They differ by the valuation term of round 24, small on this short day."""
    prep, res = short_day
    bus, s = res.day.per_bus, res.summary
    battery = prep.wiring.plant.battery
    chem_kwh = (battery.stored_energy_j(bus.end_soc.to_numpy()) - battery.stored_energy_j(bus.start_soc.to_numpy())).sum() / J_PER_KWH
    assert s["chemical_energy_change_kwh"] == pytest.approx(chem_kwh, rel=1e-9)
    v = s["stored_energy_value_eur_per_kwh"]
    assert s["net_charging_cost_chemical_eur"] == pytest.approx(s["charging_cost_eur"] - chem_kwh * v, rel=1e-9)
    assert s["chemical_energy_change_kwh"] != s["stored_energy_change_kwh"]
    assert abs(s["chemical_energy_change_kwh"] - s["stored_energy_change_kwh"]) < 0.05 * abs(s["stored_energy_change_kwh"]) + 0.5
