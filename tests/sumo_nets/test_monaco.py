"""Monaco: real netconvert build, stop matching and a real sumo run of every matched line."""

from __future__ import annotations

import json
import subprocess
import xml.etree.ElementTree as ET

import pytest

from sumo_nets.matching import OsmStop, PtRelation, match_relation
from sumo_nets.monaco import INVENTED_OPERATORS, build_monaco
from sumo_nets.pt_relations import parse_pt_relations
from sumo_nets.shared_data import shared_data_dir
from sumo_nets.osm_import import sumo_home, sumo_tool_env

pytestmark = pytest.mark.shared_data

REAL_LINES = {"1", "2", "3", "4", "5", "6", "100"}


@pytest.fixture(scope="session")
def most_dir():
    shared = shared_data_dir()
    if shared is None or not (shared / "most" / "pt.osm").is_file():
        pytest.skip("needs <repo>/../shared/data/most (MoST Monaco OSM extracts); absent here")
    return shared / "most"


@pytest.fixture(scope="session")
def monaco(most_dir, tmp_path_factory):
    return build_monaco(most_dir, tmp_path_factory.mktemp("monaco_cache"))


@pytest.fixture(scope="session")
def net(monaco):
    import sumolib

    return sumolib.net.readNet(str(monaco.network.net_file))


def test_relations_parsed_with_invented_flag(most_dir):
    rels = parse_pt_relations(most_dir / "pt.osm", invented_operators=INVENTED_OPERATORS)
    refs = {r.ref.split(":")[0] for r in rels}
    assert REAL_LINES <= refs
    assert {"M1", "M2", "M3", "M4", "M5"} <= refs
    for r in rels:
        assert r.invented == r.ref.startswith("M"), r.ref
        assert r.stops and not r.missing_nodes
    assert all(r.ref.split(":")[0] != "M0" for r in rels), "train relations must not be read as bus"


def test_lanes_have_elevation(monaco):
    shapes = [ln.get("shape") for ln in ET.parse(monaco.network.net_file).getroot().iter("lane")]
    zs = [float(p.split(",")[2]) for s in shapes[:2000] for p in s.split() if p.count(",") == 2]
    assert len(zs) > 1000 and max(zs) - min(zs) > 100.0  # Monaco climbs from the sea to > 100 m


def test_real_lines_fully_matched_and_lengths(monaco):
    rep = monaco.report
    real = rep[rep["line_id"].str.split(":").str[0].isin(REAL_LINES)]
    assert len(real) == 14  # both directions of 1-6 and 100
    # Every stop of every real line is matched (nothing silently dropped either way).
    assert (real["stops_matched"] == real["stops_in_relation"]).all(), real[["line_id", "unmatched"]]
    l100 = rep[rep["line_id"].str.startswith("100:")]["length_m"]
    # The MoST README gives about 12.6 km for Monaco-Nice within this extract.
    assert l100.between(11_000.0, 14_000.0).all(), l100
    city = real[~real["line_id"].str.startswith("100:")]["length_m"]
    assert city.between(2_000.0, 8_000.0).all(), city


def test_busstops_and_lines_consistent(monaco, net):
    stops = {s.get("id"): s for s in ET.parse(monaco.busstops_file).getroot().iter("busStop")}
    assert stops and all(s.get("lines") for s in stops.values())
    assert all(s.get("name", "x") for s in stops.values())
    doc = json.loads(monaco.lines_file.read_text())
    assert doc["format"] == "ebus-lines/1"
    for line in doc["lines"]:
        for st in line["stops"]:
            xml = stops[st["id"]]
            assert xml.get("lane") == st["lane"] and st["edge"] in line["edges"]
            assert line["id"] in xml.get("lines").split()
            lane_len = net.getLane(st["lane"]).getLength()
            assert 0.0 <= st["start_pos_m"] < st["end_pos_m"] <= lane_len + 1e-6
        # Consecutive edges are connected for buses.
        for a, b in zip(line["edges"], line["edges"][1:]):
            assert net.getEdge(b) in net.getEdge(a).getAllowedOutgoing("bus"), (line["id"], a, b)


def test_unreachable_stop_is_reported_not_dropped(most_dir, net):
    rel = next(r for r in parse_pt_relations(most_dir / "pt.osm", invented_operators=INVENTED_OPERATORS) if r.ref == "1:SaintRoman")
    sea = OsmStop(node_id=-1, lon_deg=7.43, lat_deg=43.70, name="in the sea")
    broken = PtRelation(rel.relation_id, rel.ref, rel.name, rel.operator, rel.invented,
                        rel.stops[:5] + (sea,) + rel.stops[5:], missing_nodes=(999,))
    ml = match_relation(net, broken)
    assert len(ml.stops) == len(rel.stops)
    reasons = {n: r for n, _, r in ml.unmatched}
    assert set(reasons) == {-1, 999}
    assert "no bus lane within" in reasons[-1] and "missing" in reasons[999]


def test_sumo_drives_every_matched_line_end_to_end(monaco, tmp_path):
    doc = json.loads(monaco.lines_file.read_text())
    lines = [ln for ln in doc["lines"] if len(ln["stops"]) >= 2]
    rows = ['<routes>', '<vType id="bus" vClass="bus" length="12"/>']
    for k, ln in enumerate(lines):
        rows.append(f'<vehicle id="{ln["id"]}" type="bus" depart="{2 * k}">'
                    f'<route edges="{" ".join(ln["edges"])}"/>')
        rows += [f'<stop busStop="{s["id"]}" duration="5"/>' for s in ln["stops"]]
        rows.append("</vehicle>")
    rows.append("</routes>")
    routes = tmp_path / "buses.rou.xml"
    routes.write_text("\n".join(rows))
    out = {k: tmp_path / f"{k}.xml" for k in ("tripinfo", "stop", "statistic")}
    proc = subprocess.run(
        [str(sumo_home() / "bin" / "sumo"), "-n", str(monaco.network.net_file),
         "-a", str(monaco.busstops_file), "-r", str(routes), "--end", "7200", "--no-step-log",
         "--tripinfo-output", str(out["tripinfo"]), "--stop-output", str(out["stop"]),
         "--statistic-output", str(out["statistic"])],
        capture_output=True, text=True, env=sumo_tool_env(), check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    arrived = {t.get("id"): float(t.get("routeLength"))
               for t in ET.parse(out["tripinfo"]).getroot().iter("tripinfo")}
    served: dict[str, int] = {}
    for s in ET.parse(out["stop"]).getroot().iter("stopinfo"):
        served[s.get("id")] = served.get(s.get("id"), 0) + 1
    teleports = int(next(ET.parse(out["statistic"]).getroot().iter("teleports")).get("total"))
    assert teleports == 0
    for ln in lines:
        assert ln["id"] in arrived, f"line {ln['id']} did not reach its last edge"
        assert served.get(ln["id"], 0) == len(ln["stops"]), ln["id"]
        # sumo's length adds junction-internal lanes and the full end edges: never shorter.
        assert arrived[ln["id"]] >= ln["length_m"] - 1.0


def test_rebuild_cached_and_fresh_is_identical(monaco, most_dir, tmp_path):
    again = build_monaco(most_dir, monaco.network.net_file.parent.parent)
    assert again.lines_file == monaco.lines_file
    assert again.report.equals(monaco.report)
    fresh = build_monaco(most_dir, tmp_path)
    for a, b in [(monaco.network.net_file, fresh.network.net_file),
                 (monaco.busstops_file, fresh.busstops_file), (monaco.lines_file, fresh.lines_file)]:
        assert a.read_bytes() == b.read_bytes(), a.name
