"""Monaco registered as a built network: round-trip lines from paired OSM relations, real sumo run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from ecp.errors import InputError
from sumo_nets import monaco
from sumo_nets.build import _bus_path, build_network, known_networks
from sumo_nets.lines import line_polyline, line_route
from sumo_nets.osm_import import sumo_home, sumo_tool_env
from sumo_nets.relation_lines import round_trip

REPO = Path(__file__).resolve().parents[2]
FILES = ("net.net.xml", "stops.add.xml", "lines.rou.xml", "lines.json")

needs_data = pytest.mark.skipif(
    not monaco.data_available(),
    reason=f"needs {monaco.most_data_dir()} (MoST Monaco OSM extracts; public original {monaco.MOST_ORIGIN})")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    if not monaco.data_available():
        pytest.skip(f"needs {monaco.most_data_dir()} (MoST Monaco OSM extracts); absent here")
    return build_network("monaco", tmp_path_factory.mktemp("cache"))


@pytest.fixture(scope="module")
def net(built):
    import sumolib

    return sumolib.net.readNet(str(built.net_file), withInternal=True)


@pytest.fixture(scope="module")
def matched(built):
    """The per-direction matched relations (``ebus-lines/1``) the round trips were made from."""
    entry = next((built.directory.parents[2] / "imports").glob("monaco-*"))
    doc = json.loads(next(entry.glob("monaco.lines.*.json")).read_text(encoding="utf-8"))
    return {ln["id"]: ln for ln in doc["lines"]}


def test_missing_data_is_one_line_input_error(monkeypatch, tmp_path):
    monkeypatch.setattr(monaco, "most_data_dir", lambda: tmp_path / "most")
    assert "monaco" not in known_networks() and "adlershof" in known_networks()
    with pytest.raises(InputError, match=r"needs MoST's Monaco OSM data in .*lcodeca/MoSTScenario") as exc:
        build_network("monaco", tmp_path / "cache")
    assert "\n" not in str(exc.value)


@needs_data
def test_listed_where_data_exists():
    from sumo_nets import helsinki

    assert known_networks() == (("adlershof", "helsinki", "monaco") if helsinki.data_available()
                                else ("adlershof", "monaco"))


def test_round_trip_lines(built, net):
    assert [ln.line_id for ln in built.lines] == ["1", "2", "3", "4", "5", "6"]
    terminals = {ln.line_id: ln.terminal_stop_id for ln in built.lines}
    assert terminals["3"] == terminals["4"] == terminals["6"] == "stop1690213023"  # Fontvieille
    for ln in built.lines:
        assert ln.stops[0].stop_id == ln.stops[-1].stop_id == ln.terminal_stop_id == ln.charger_stop_id
        assert ln.edges[0] == ln.stops[0].edge_id and ln.edges[-1] == ln.stops[-1].edge_id
        assert ln.depart_pos_m == ln.arrival_pos_m
        for a, b in zip(ln.edges, ln.edges[1:]):
            assert net.getEdge(b) in net.getEdge(a).getAllowedOutgoing("bus"), (ln.line_id, a, b)


def test_every_matched_stop_of_both_directions_is_called(built, matched):
    for rt in monaco.ROUND_TRIPS:
        calls = [s.stop_id for s in built.line(rt.line_id).stops]
        both = [s["id"] for s in matched[rt.outbound]["stops"]] + [s["id"] for s in matched[rt.inbound]["stops"]]
        assert set(calls) == set(both), rt.line_id
        out, inb = matched[rt.outbound]["stops"], matched[rt.inbound]["stops"]
        far_meet, home_meet = out[-1]["id"] == inb[0]["id"], inb[-1]["id"] == out[0]["id"]
        # a stop where the directions meet is called once; elsewhere the terminal is called again
        assert len(calls) == len(out) + len(inb) - far_meet + (not home_meet), rt.line_id

def test_which_directions_meet(net, matched):
    """4, 5, 6 meet at both ends; 1 at one end; 2 and 3 at neither; 100 cannot be joined."""
    def meets(a, b):
        return matched[a]["stops"][-1]["id"] == matched[b]["stops"][0]["id"]

    ends = {rt.line_id: (meets(rt.outbound, rt.inbound), meets(rt.inbound, rt.outbound))
            for rt in monaco.ROUND_TRIPS}
    assert ends == {"1": (True, False), "2": (False, False), "3": (False, False),
                    "4": (True, True), "5": (True, True), "6": (True, True)}
    for rt in monaco.ROUND_TRIPS:
        _, _, conns = round_trip(net, rt, matched, monaco.MAX_CONNECTION_M, "Monaco")
        assert all(0.0 <= c <= monaco.MAX_CONNECTION_M for c in conns)
        assert (np.asarray(conns) == 0.0).tolist() == [ends[rt.line_id][0], ends[rt.line_id][1]][
            ::(1 if rt.terminal == "outbound_first" else -1)], rt.line_id
    last, first = matched["100:Menton"]["stops"][-1]["edge"], matched["100:Nice"]["stops"][0]["edge"]
    with pytest.raises(InputError, match="no bus path"):
        _bus_path(net, last, first)
    assert "100" in monaco.LEFT_OUT


def test_stops_and_routes_files(built):
    stops = {s.get("id"): s for s in ET.parse(built.stops_file).getroot().iter("busStop")}
    assert stops and all(s.get("lines") and s.get("name") for s in stops.values())
    routes = {r.get("id"): r for r in ET.parse(built.routes_file).getroot().iter("route")}
    for ln in built.lines:
        r = routes[f"line_{ln.line_id}"]
        assert r.get("edges").split() == list(ln.edges)
        assert [s.get("busStop") for s in r.iter("stop")] == [s.stop_id for s in ln.stops[1:]]
        for s in ln.stops:
            assert ln.line_id in stops[s.stop_id].get("lines").split()


def test_rebuild_identical_and_cached(built, tmp_path):
    again = build_network("monaco", built.directory.parents[2])
    assert again.from_cache and again.directory == built.directory and again.lines == built.lines
    fresh = build_network("monaco", tmp_path)
    assert not fresh.from_cache and fresh.directory.name == built.directory.name
    for name in FILES:
        assert (fresh.directory / name).read_bytes() == (built.directory / name).read_bytes(), name


def test_sumo_drives_every_round_trip(built, tmp_path):
    vehicles = "\n".join(
        f'    <vehicle id="bus_{ln.line_id}" type="bus" route="line_{ln.line_id}" depart="{10 * i}" '
        f'departPos="{ln.depart_pos_m}" arrivalPos="{ln.arrival_pos_m}" departLane="best"/>'
        for i, ln in enumerate(built.lines))
    (tmp_path / "buses.rou.xml").write_text(f"<routes>\n{vehicles}\n</routes>\n", encoding="utf-8")
    cmd = [str(sumo_home() / "bin" / "sumo"), "-n", str(built.net_file), "-a", str(built.stops_file),
           "-r", f"{built.routes_file},{tmp_path / 'buses.rou.xml'}", "--end", "5400", "--no-step-log",
           "--tripinfo-output", str(tmp_path / "trips.xml"), "--statistic-output", str(tmp_path / "stats.xml"),
           "--stop-output", str(tmp_path / "stops.xml")]
    r = subprocess.run(cmd, capture_output=True, text=True, env=sumo_tool_env(), timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert ET.parse(tmp_path / "stats.xml").getroot().find("teleports").get("total") == "0"
    trips = {t.get("id"): t for t in ET.parse(tmp_path / "trips.xml").getroot().iter("tripinfo")}
    calls: dict[str, list[str]] = {}
    for s in ET.parse(tmp_path / "stops.xml").getroot().iter("stopinfo"):
        calls.setdefault(s.get("id"), []).append(s.get("busStop"))
    for ln in built.lines:
        t = trips[f"bus_{ln.line_id}"]  # present only if the bus arrived
        assert float(t.get("arrivalPos")) == pytest.approx(ln.arrival_pos_m, abs=0.5)
        assert calls[f"bus_{ln.line_id}"] == [s.stop_id for s in ln.stops[1:]], ln.line_id
        # the ECP polyline and SUMO agree on the round trip's length
        assert line_polyline(built, ln.line_id).length_m == pytest.approx(float(t.get("routeLength")), rel=0.01)


def test_lane_elevation_along_every_line(built):
    """The lanes carry z (netconvert --osm.elevation): every line climbs and descends equally."""
    import sumolib

    net3 = sumolib.net.readNet(str(built.net_file))
    for ln in built.lines:
        z = np.concatenate([np.asarray(net3.getEdge(e).getLanes()[0].getShape3D())[:, 2] for e in ln.edges])
        dz = np.diff(z)
        assert z.max() - z.min() > 40.0, ln.line_id  # Monaco: from the harbour up the hills
        assert dz[dz > 0].sum() == pytest.approx(-dz[dz < 0].sum(), abs=15.0), ln.line_id


def test_line_route_has_grade(built):
    route = line_route(built, "4")
    assert route.grade is not None and np.abs(route.grade).max() > 0.05


def test_cli_build_and_list(built):
    cache = str(built.directory.parents[2])
    r = subprocess.run([sys.executable, "-m", "sumo_nets", "build", "monaco", "--cache", cache], cwd=REPO,
                       capture_output=True, text=True, check=True, env={**os.environ})
    assert "reused" in r.stdout and " km" in r.stdout
    r2 = subprocess.run([sys.executable, "-m", "sumo_nets", "list"], cwd=REPO, capture_output=True, text=True,
                        check=True, env={**os.environ, "EBUS_CACHE": cache})
    assert "monaco:" in r2.stdout
    for lid in ("1", "2", "3", "4", "5", "6"):
        assert f"  {lid}: Bus {lid}" in r2.stdout
