"""Adlershof bus lines: drivable by buses, stop spacing, real sumo run, ECP route length."""

from __future__ import annotations

import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import sumolib

from ecp import Route
from sumo_nets.build import build_network, route_via
from sumo_nets.lines import edge_offsets, line_polyline, line_route


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return build_network("adlershof", tmp_path_factory.mktemp("cache"))


@pytest.fixture(scope="module")
def net(built):
    return sumolib.net.readNet(str(built.net_file))


@pytest.fixture(scope="module")
def sumo_run(built, tmp_path_factory):
    """One bus per line, real sumo binary, tripinfo and statistics written."""
    import sumo

    home = Path(sumo.SUMO_HOME)
    out = tmp_path_factory.mktemp("run")
    vehicles = "\n".join(
        f'    <vehicle id="bus_{ln.line_id}" type="bus" route="line_{ln.line_id}" depart="{10 * i}" '
        f'departPos="{ln.depart_pos_m}" arrivalPos="{ln.arrival_pos_m}" departLane="best"/>'
        for i, ln in enumerate(built.lines))
    (out / "buses.rou.xml").write_text(f"<routes>\n{vehicles}\n</routes>\n", encoding="utf-8")
    env = {**os.environ, "PROJ_DATA": str(home / "data" / "proj"), "PROJ_LIB": str(home / "data" / "proj")}
    cmd = [str(home / "bin" / "sumo"), "-n", str(built.net_file), "-a", str(built.stops_file),
           "-r", f"{built.routes_file},{out / 'buses.rou.xml'}", "--end", "2400", "--no-step-log",
           "--tripinfo-output", str(out / "trips.xml"), "--statistic-output", str(out / "stats.xml"),
           "--stop-output", str(out / "stops.xml")]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    return r, out


def test_at_least_three_lines_with_named_streets(built, net):
    assert len(built.lines) >= 3
    for ln in built.lines:
        names = {net.getEdge(e).getName() for e in ln.edges}
        assert "Rudower Chaussee" in names
        assert ln.terminal_stop_id == ln.stops[0].stop_id == ln.stops[-1].stop_id
        assert ln.charger_stop_id == "ADL"


def test_edges_connected_and_allow_bus(built, net):
    for ln in built.lines:
        for a, b in zip(ln.edges, ln.edges[1:]):
            ea, eb = net.getEdge(a), net.getEdge(b)
            assert ea.allows("bus") and eb.allows("bus"), (ln.line_id, a, b)
            assert eb in ea.getAllowedOutgoing("bus"), (ln.line_id, a, b)


def test_route_expansion_is_deterministic(net):
    via = ["541676219", "143308587#0", "52036180#4"]
    assert route_via(net, via) == route_via(net, via)
    assert route_via(net, via)[0] == via[0] and route_via(net, via)[-1] == via[-1]


def test_stop_spacing_and_length(built):
    for ln in built.lines:
        poly = line_polyline(built, ln.line_id)
        gaps = np.diff(np.concatenate([[0.0], poly.stop_distance_m]))
        assert gaps.min() >= 250 and gaps.max() <= 600, (ln.line_id, gaps)
        assert poly.stop_distance_m[-1] == pytest.approx(poly.length_m, abs=1e-6)
        assert 4000 < poly.length_m < 10000
        print(f"{ln.line_id}: {poly.length_m / 1000:.2f} km, {len(gaps)} stops, mean gap {gaps.mean():.0f} m")
    assert max(line_polyline(built, ln.line_id).length_m for ln in built.lines) > 8700


def test_polyline_is_continuous_and_plausible(built, net):
    for ln in built.lines:
        poly = line_polyline(built, ln.line_id)
        seg = np.hypot(np.diff(poly.x_m), np.diff(poly.y_m))
        # no segment longer than the longest edge: no jumps across missing junction lanes
        assert seg.max() <= max(net.getEdge(e).getLength() for e in ln.edges) + 1.0
        assert np.all(seg > 0)
        assert np.all(np.diff(poly.distance_m) > 0)
        assert np.all((poly.speed_limit_mps >= 5) & (poly.speed_limit_mps <= 16.7))
        # a closed round trip: departure and arrival are the same point
        assert np.hypot(poly.x_m[0] - poly.x_m[-1], poly.y_m[0] - poly.y_m[-1]) < 1e-6


def test_sumo_drives_every_line_to_its_end_without_teleport(built, sumo_run):
    r, out = sumo_run
    stats = ET.parse(out / "stats.xml").getroot()
    assert stats.find("teleports").get("total") == "0"
    trips = {t.get("id"): t for t in ET.parse(out / "trips.xml").getroot().iter("tripinfo")}
    stops = [s.get("busStop") for s in ET.parse(out / "stops.xml").getroot().iter("stopinfo")]
    for ln in built.lines:
        t = trips[f"bus_{ln.line_id}"]  # present only if the bus arrived
        assert t.get("arrivalLane").startswith(ln.edges[-1] + "_")
        assert float(t.get("arrivalPos")) == pytest.approx(ln.arrival_pos_m, abs=0.5)
        assert stops.count(ln.terminal_stop_id) >= 1
    assert "Teleporting" not in r.stderr


def test_line_route_length_matches_sumo(built, sumo_run):
    _, out = sumo_run
    trips = {t.get("id"): t for t in ET.parse(out / "trips.xml").getroot().iter("tripinfo")}
    for ln in built.lines:
        route = line_route(built, ln.line_id)
        assert isinstance(route, Route)
        sumo_len = float(trips[f"bus_{ln.line_id}"].get("routeLength"))
        assert route.length_m == pytest.approx(sumo_len, rel=0.01), ln.line_id
        assert route.is_stop.sum() == len(ln.stops) - 1
        assert 13.45 < route.lon_deg.min() and route.lon_deg.max() < 13.58
        assert 52.42 < route.lat_deg.min() and route.lat_deg.max() < 52.46
        assert np.median(np.diff(route.distance_m)) == pytest.approx(6.8, rel=0.1)


def test_edge_offsets_map_stop_positions(built):
    for ln in built.lines:
        eo = edge_offsets(built, ln.line_id)
        poly = line_polyline(built, ln.line_id)
        assert eo.edge_ids == ln.edges and np.all(np.diff(eo.start_m) > 0)
        idx = [s.route_index for s in ln.stops[1:]]
        pos = [s.end_pos_m for s in ln.stops[1:]]
        np.testing.assert_allclose(eo.distance_m(idx, pos), poly.stop_distance_m, atol=1e-9)
        assert eo.distance_m(0, ln.depart_pos_m) == pytest.approx(0.0, abs=1e-9)
        # the polyline point at an edge's start is that lane's first shape point
        k = len(ln.edges) // 2
        i = np.searchsorted(poly.distance_m, eo.start_m[k])
        assert poly.distance_m[i] == pytest.approx(eo.start_m[k], abs=0.01)
