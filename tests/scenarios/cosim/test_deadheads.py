"""Deadheads driven in SUMO: a depot away from the terminal, pull-out and pull-in on real streets."""
import dataclasses

import numpy as np
import pandas as pd
import pytest

from scenarios.app import run_scenario
from scenarios.config import default_scenario


@pytest.fixture(scope="module")
def depot_day(tmp_path_factory):
    """The default morning's first three departures, the depot at stop S12 (on X1/X2, about
    0.8 km from the terminal ADL, where the charger is); static mode."""
    s = default_scenario().replace(**{"planning.energy_source": "ecp"})  # the ECP's plan: no planning history to simulate
    s = dataclasses.replace(s, fleet=dataclasses.replace(s.fleet, depot="S12"))
    out = tmp_path_factory.mktemp("depot") / "run"
    summaries, trips, instance, plan = run_scenario(s, out, modes=("static",), until="06:06")
    return summaries[0], trips, instance, pd.read_parquet(out / "deadheads_static.parquet"), out


def test_every_bus_pulls_out_from_the_depot_and_back_in(depot_day):
    summary, trips, instance, dh, _ = depot_day
    assert instance.fleet.depot == "S12" and instance.deadheads.locations == ("ADL", "S12")
    ran = trips[trips.actual_departure_s.notna()]
    assert len(ran) == 3
    for bus, g in ran.groupby("bus_id"):
        legs = dh[dh.bus_id == bus].sort_values("departure_s")
        # out from the depot before its first trip, back after its last one; nothing else
        assert legs.from_stop.tolist() == ["S12", "ADL"] and legs.to_stop.tolist() == ["ADL", "S12"]
        assert legs.arrival_s.iloc[0] <= g.actual_departure_s.min()
        assert legs.departure_s.iloc[1] >= g.actual_arrival_s.max()
    assert set(dh.bus_id) == set(ran.bus_id)  # the standing buses never left the depot
    assert dh.arrived.all()
    # driven in SUMO: real times and the plant's energy, not the planned matrix entries
    assert (dh.driven_time_s > 60).all() and (dh.energy_battery_true_kwh > 0.5).all()
    assert not np.allclose(dh.driven_time_s, dh.planned_time_s)
    for _, r in dh.iterrows():
        assert r.distance_m == pytest.approx(instance.deadheads.leg(r.from_stop, r.to_stop).distance_m, rel=0.05)


def test_the_ledger_books_the_driven_deadheads(depot_day):
    summary, trips, instance, dh, _ = depot_day
    planned_km = sum(instance.deadheads.leg(a, b).distance_m for a, b in zip(dh.from_stop, dh.to_stop)) / 1000
    assert summary["deadhead_km"] == pytest.approx(planned_km, rel=1e-9)
    # everything driven is the trips' battery energy plus the deadheads'; a trip's row counts
    # from SUMO's insertion, the ledger from the StartTrip command (a few seconds of auxiliary
    # draw, <= 0.02 kWh, while a bus waits to pull out at the terminal)
    driven = trips.actual_energy_kwh.sum() + dh.energy_battery_true_kwh.sum()
    assert summary["energy_driven_kwh"] == pytest.approx(driven, abs=0.02 * len(trips))
    assert summary["energy_driven_kwh"] - trips.actual_energy_kwh.sum() > 6 * 0.5  # the six legs count


def test_the_day_ends_when_the_buses_are_back(depot_day):
    summary, trips, instance, dh, out = depot_day
    soc = pd.read_parquet(out / "soc_static.parquet")
    last = soc[soc.time_s == soc.time_s.max()]
    assert (last.state == "idle").all()
    assert soc.time_s.max() == pytest.approx(dh.arrival_s.max(), abs=60.0)
