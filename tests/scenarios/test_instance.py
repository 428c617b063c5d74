"""build_instance on the real Adlershof network with hand-made line facts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ecp.errors import InputError
from scenarios.config import default_scenario, load_scenario
from scenarios.cosim.facts import DEADHEAD_EXTRA_S, deadhead_legs
from scenarios.instance import LineFacts, build_instance, instance_places
from scenarios.plant import FleetDistributions
from sumo_nets.deadheads import deadhead_path

FACTS = {"X1": LineFacts(5720.0, 820.0, 3.5e6 * 3.6), "X2": LineFacts(5273.0, 780.0, 3.2e6 * 3.6),
         "X3": LineFacts(9265.0, 1340.0, 5.7e6 * 3.6)}

TINY = """
[scenario]
name = "tiny"
network = "adlershof"
seed = 0
traffic = "none"
service_start = "06:00"
service_end = "07:00"

[[lines]]
id = "{line}"
headways = [{{ from = "06:00", to = "06:30", minutes = 20 }}, {{ from = "06:30", to = "07:00", minutes = 10 }}]

[fleet]
buses = 2
{fleet}
{chargers}
"""


@pytest.fixture(scope="module")
def built(adlershof):
    return adlershof  # the session's network (tests/conftest.py), built into a temporary cache


def tiny(line="X1", fleet="", chargers=""):
    return load_scenario(TINY.format(line=line, fleet=fleet, chargers=chargers))


def test_default_instance_trips_by_hand(built):
    inst = build_instance(default_scenario(), built, FACTS)
    tt = inst.timetable
    # by hand from default.toml: X1 4 + 9 + 4, X2 (shifted 5 min) 4 + 9 + 4, X3 3 + 6 + 3
    lines = [t.line_id for t in tt.trips]
    assert (len(tt), lines.count("X1"), lines.count("X2"), lines.count("X3")) == (46, 17, 17, 12)
    x1 = [t for t in tt.trips if t.line_id == "X1"]
    hhmm = [f"{int(t.departure_s // 3600):02d}:{int(t.departure_s // 60 % 60):02d}" for t in x1]
    assert hhmm[:6] == ["06:00", "06:15", "06:30", "06:45", "07:00", "07:10"]
    assert hhmm[-5:] == ["08:20", "08:30", "08:45", "09:00", "09:15"]
    x2_first = min(t.departure_s for t in tt.trips if t.line_id == "X2")
    assert x2_first == 6 * 3600 + 300
    for t in tt.trips:  # loops: one trip per departure, from the terminal back to it
        assert t.origin == t.destination == "ADL" and t.direction == 0
        facts = FACTS[t.line_id]
        assert (t.distance_m, t.planned_energy_j) == (facts.distance_m, facts.planned_energy_j)
        running_min = {"X1": 22, "X2": 21, "X3": 35}[t.line_id]  # the file's running_time_min wins
        assert t.arrival_s - t.departure_s == pytest.approx(running_min * 60.0, abs=1e-9)


def test_default_instance_fleet_chargers_tariff(built):
    inst = build_instance(default_scenario(), built, FACTS)
    f, b = inst.fleet, inst.fleet.battery
    assert (f.n_buses, f.n_spares, f.depot) == (9, 1, "ADL")
    assert (b.capacity_j, b.soc_min, b.soc_max, b.reserve_soc, b.initial_soc) == (288 * 3.6e6, 0.10, 0.95, 0.30, 0.40)
    (c,) = inst.chargers
    assert (c.charger_id, c.location, c.power_w, c.points, c.cv_threshold_soc, c.efficiency) == \
        ("ADL-1", "ADL", 150e3, 2, 0.80, 0.95)
    assert inst.charger_at("ADL") is c
    assert inst.deadheads.locations == ("ADL",) and inst.deadheads.leg("ADL", "ADL").time_s == 0.0
    hours = np.array([3, 6.5, 7.5, 9.9, 12, 18, 21, 23]) * 3600
    assert inst.tariff.price_eur_per_kwh(hours).tolist() == [0.18, 0.24, 0.32, 0.32, 0.24, 0.32, 0.24, 0.18]
    assert inst.min_turnaround_s == 300.0


def test_running_time_from_facts_without_override(built):
    inst = build_instance(tiny(), built, FACTS)
    deps = inst.timetable.column("departure_s")
    # 06:00-06:30 every 20 min (06:00, 06:20) and 06:30-07:00 every 10 min (06:30, 06:40, 06:50)
    assert (deps - 6 * 3600).tolist() == [0, 1200, 1800, 2400, 3000]
    assert np.allclose(inst.timetable.column("arrival_s") - deps, 820.0)
    assert inst.chargers == () and inst.fleet.depot == "ADL"


@pytest.mark.parametrize("kwargs, facts, pattern", [
    (dict(line="X9"), FACTS, r"^<text>: \[lines\[0\]\] id: line 'X9' is not in network 'adlershof' \(known: X1, X2, X3\)$"),
    (dict(), {"X2": FACTS["X2"]}, r"^line_facts: no facts for line 'X1' of <text>$"),
    (dict(fleet='depot = "NOPE"'), FACTS, r"^<text>: \[fleet\] depot: unknown stop 'NOPE' in network 'adlershof'"),
    (dict(fleet='depot = "S01"'), FACTS, r"^<text>: places ADL, S01: deadhead legs between them are needed"),
    (dict(chargers='[[chargers]]\nid = "c"\nlocation = "S03"\npower_kw = 150'), FACTS,
     r"^<text>: places ADL, S03: deadhead legs between them are needed"),
    (dict(chargers='[[chargers]]\nid = "c"\nlocation = "ZZ"\npower_kw = 150'), FACTS,
     r"^<text>: \[chargers\[0\]\] location: unknown stop 'ZZ'"),
    (dict(), {"X1": LineFacts(5720.0, 820.0, 300 * 3.6e6)}, r"^<text>: trip X1_0_0000 planned_energy_j: exceeds"),
])
def test_bad_scenario_for_network(built, kwargs, facts, pattern):
    with pytest.raises(InputError, match=pattern) as info:
        build_instance(tiny(**kwargs), built, facts)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("args, name", [((0.0, 800.0, 1e6), "distance_m"), ((5e3, math.nan, 1e6), "running_time_s"),
                                        ((5e3, 800.0, -1.0), "planned_energy_j"), ((5e3, True, 1.0), "running_time_s")])
def test_line_facts_validated(args, name):
    with pytest.raises(InputError, match=rf"^LineFacts\.{name}: must be a finite number"):
        LineFacts(*args)


def test_the_service_window_selects_the_departures(built):
    # TINY's X1 departs 06:00, 06:20, 06:30, 06:40, 06:50; the window [06:00, 06:35) keeps three
    s = tiny()
    assert len(build_instance(s, built, FACTS).timetable) == 5
    cut = build_instance(s.replace(service_end="06:35"), built, FACTS).timetable
    assert [t.departure_s for t in cut.trips] == [6 * 3600.0, 6 * 3600.0 + 1200, 6 * 3600.0 + 1800]
    with pytest.raises(InputError, match=r"service_start/service_end: no departure"):
        build_instance(s.replace(service_start="06:51", service_end="06:55"), built, FACTS)


def test_a_depot_and_a_charger_away_from_the_terminal_get_driven_deadhead_legs(built):
    s = tiny(fleet='depot = "S12"', chargers='[[chargers]]\nid = "c"\nlocation = "S03"\npower_kw = 150')
    places = instance_places(s, built)
    assert places == ("ADL", "S03", "S12")
    legs = deadhead_legs(built, places, FleetDistributions(ambient_temperature_c=0.0))
    assert set(legs) == {(a, b) for a in places for b in places if a != b}
    inst = build_instance(s, built, FACTS, legs)
    dh = inst.deadheads
    assert inst.fleet.depot == "S12" and dh.locations == places
    for (a, b), leg in legs.items():
        assert dh.leg(a, b) == leg
        # the ECP's empty road: slower than 30 km/h on average once stopped at both ends, and a
        # path at least as long as the straight line between the stops
        assert leg.time_s > DEADHEAD_EXTRA_S + leg.distance_m / (50 / 3.6)
        assert 0.3e6 < leg.energy_j / (leg.distance_m / 1000) < 15e6  # 0.1-4 kWh/km, heating included
    # not symmetric: the one-way streets differ (S12 -> ADL is shorter than ADL -> S12)
    assert dh.leg("S12", "ADL").distance_m < dh.leg("ADL", "S12").distance_m
    with pytest.raises(InputError, match=r"^<text>: deadheads: missing leg 'ADL' -> 'S03'$"):
        build_instance(s, built, FACTS, {k: v for k, v in legs.items() if k != ("ADL", "S03")})


def test_deadhead_paths_follow_connected_bus_edges(built):
    import sumolib

    net = sumolib.net.readNet(str(built.net_file))
    for a, b in [("ADL", "S12"), ("S12", "ADL"), ("S20", "S03")]:
        p = deadhead_path(built, a, b)
        assert (p.src, p.dest) == (a, b) and p.route_id == f"deadhead_{a}__{b}"
        for e1, e2 in zip(p.edges, p.edges[1:]):
            assert net.getEdge(e2) in net.getEdge(e1).getAllowedOutgoing("bus"), (a, b, e1, e2)
        assert 0 <= p.depart_pos_m <= net.getEdge(p.edges[0]).getLength()
        assert 0 <= p.arrival_pos_m <= net.getEdge(p.edges[-1]).getLength()
    with pytest.raises(InputError, match=r"^place 'NOPE': not a bus stop of network 'adlershof'$"):
        deadhead_path(built, "ADL", "NOPE")
