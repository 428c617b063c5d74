"""Signal programs along the Adlershof lines: positions, timing, and the LineHistory format."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecp.errors import InputError
from sumo_nets.build import build_network
from sumo_nets.lines import line_polyline, line_route
from sumo_nets.signals import LineSignals, line_signals, signal_places


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return build_network("adlershof", tmp_path_factory.mktemp("cache"))


@pytest.fixture(scope="module")
def signals(built):
    return {ln.line_id: line_signals(built, ln.line_id) for ln in built.lines}


@pytest.fixture(scope="module")
def net_xml(built):
    """The net's tlLogic phases and controlled connections, read independently of sumolib."""
    root = ET.parse(built.net_file).getroot()
    logics = {tl.get("id"): tl for tl in root.iter("tlLogic")}
    conns = {}
    for c in root.iter("connection"):
        if c.get("tl"):
            conns.setdefault((c.get("from"), c.get("to")), []).append(c)
    lanes = {ln.get("id"): ln for ln in root.iter("lane")}
    return logics, conns, lanes


def test_positions_within_route_and_increasing(built, signals):
    for ln in built.lines:
        s = signals[ln.line_id]
        route = line_route(built, ln.line_id)
        assert s.route_length_m == pytest.approx(route.length_m, abs=1e-6)
        assert s.n_signals > 0
        assert np.all(s.distance_m >= 0) and np.all(s.distance_m <= route.length_m)
        assert np.all(np.diff(s.distance_m) > 0), ln.line_id
        assert np.all(np.diff(s.route_index) > 0)


def test_cycle_green_red_consistent(built, signals, net_xml):
    logics, _, _ = net_xml
    for s in signals.values():
        for k, tls in enumerate(s.tls_id):
            phases = logics[tls].findall("phase")
            assert s.cycle_s[k] == pytest.approx(sum(float(p.get("duration")) for p in phases), abs=1e-9)
            assert s.program_type[k] == logics[tls].get("type")
        assert np.allclose(s.green_s + s.red_s, s.cycle_s, atol=1e-9)
        p = s.stop_probability
        assert np.all((p >= 0) & (p <= 1))
        assert np.allclose(s.mean_wait_s, s.red_s / 2, atol=1e-12)
        assert np.allclose(s.expected_wait_s, s.red_s ** 2 / (2 * s.cycle_s), atol=1e-9)


def test_hand_checked_signal_from_xml(built, signals, net_xml):
    """Every passage: its link is a controlled connection of the route's edge pair, its green
    is the XML phases green at that index, its stop line is where the lane ends on the map."""
    logics, conns, lanes = net_xml
    for ln in built.lines:
        s = signals[ln.line_id]
        poly = line_polyline(built, ln.line_id)
        for k in range(s.n_signals):
            i = s.route_index[k]
            cands = conns[(ln.edges[i], ln.edges[i + 1])]
            mine = [c for c in cands if c.get("tl") == s.tls_id[k] and int(c.get("linkIndex")) == s.link_index[k]]
            assert len(mine) == 1, (ln.line_id, k)
            phases = logics[s.tls_id[k]].findall("phase")
            green = sum(float(p.get("duration")) for p in phases if p.get("state")[s.link_index[k]] in "Gg")
            assert s.green_s[k] == pytest.approx(green, abs=1e-9)
            lane = lanes[f"{ln.edges[i]}_{mine[0].get('fromLane')}"]
            x_end, y_end = (float(v) for v in lane.get("shape").split()[-1].split(",")[:2])
            x = np.interp(s.distance_m[k], poly.distance_m, poly.x_m)
            y = np.interp(s.distance_m[k], poly.distance_m, poly.y_m)
            assert np.hypot(x - x_end, y - y_end) < 0.05, (ln.line_id, k)


def test_one_signal_by_hand(built, signals):
    """Line X1's last signal, tlLogic 1525212345 (from the net file): phases 77 s GGr,
    3 s yyr, 5 s rrG, 5 s rrr; the line takes link 0: green 77 of a 90 s cycle."""
    s = signals["X1"]
    k = s.tls_id.index("1525212345")
    assert (s.link_index[k], s.cycle_s[k], s.green_s[k], s.red_s[k]) == (0, 90.0, 77.0, 13.0)
    assert s.stop_probability[k] == pytest.approx(13 / 90, abs=1e-12)
    assert s.mean_wait_s[k] == pytest.approx(6.5, abs=1e-12)


def test_signals_per_line_plausible(built, signals):
    # a signal every 200..600 m of an urban round trip of 5..10 km
    for ln in built.lines:
        s = signals[ln.line_id]
        spacing = s.route_length_m / s.n_signals
        assert 150 <= spacing <= 800, (ln.line_id, s.n_signals, spacing)


def test_places_format_matches_history(built, signals):
    for ln in built.lines:
        s = signals[ln.line_id]
        route = line_route(built, ln.line_id)
        point, prob, wait = signal_places(s, route)
        assert point.dtype == np.intp and point.shape == prob.shape == wait.shape == (s.n_signals,)
        assert point.min() >= 1 and point.max() <= route.n_points - 2
        assert np.all(np.diff(point) >= 0)
        d0 = route.distance_m - route.distance_m[0]
        gap = np.abs(d0[point] - s.distance_m)
        spacing = np.diff(d0).max()
        assert np.all(gap <= 0.5 * spacing + 1e-9), gap.max()
        assert np.array_equal(prob, s.stop_probability) and np.array_equal(wait, s.mean_wait_s)


def test_places_reject_a_shorter_route(built, signals):
    route = line_route(built, "X2")  # shorter than X3's round trip
    with pytest.raises(InputError, match="beyond the route"):
        signal_places(signals["X3"], route)


def test_unknown_line(built):
    with pytest.raises(InputError, match="unknown line"):
        line_signals(built, "nope")


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(1.0, 200.0), st.floats(0.0, 1.0)), min_size=1, max_size=8))
def test_validation_and_derived_invariants(rows):
    n = len(rows)
    cycle = np.array([c for c, _ in rows])
    green = np.array([c * g for c, g in rows])
    s = LineSignals("L", 1000.0, np.linspace(10.0, 900.0, n), np.arange(n), ("t",) * n, ("0",) * n,
                    ("static",) * n, np.zeros(n, int), cycle, green, cycle - green)
    assert np.all((s.stop_probability >= 0) & (s.stop_probability <= 1 + 1e-12))
    assert np.all(s.expected_wait_s <= s.mean_wait_s + 1e-12)
    with pytest.raises(InputError, match="green_s \\+ red_s"):
        LineSignals("L", 1000.0, np.linspace(10.0, 900.0, n), np.arange(n), ("t",) * n, ("0",) * n,
                    ("static",) * n, np.zeros(n, int), cycle, green, cycle - green + 1.0)


def test_validation_names_field():
    args = ("L", 100.0, np.array([50.0, 40.0]), np.array([0, 1]), ("a", "b"), ("0", "0"), ("static",) * 2,
            np.array([0, 0]), np.array([60.0, 60.0]), np.array([30.0, 30.0]), np.array([30.0, 30.0]))
    with pytest.raises(InputError, match="distance_m is not strictly increasing"):
        LineSignals(*args)
    bad = list(args)
    bad[8] = np.array([60.0, np.nan])
    with pytest.raises(InputError, match="cycle_s contains NaN"):
        LineSignals(*bad)
