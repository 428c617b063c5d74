"""OSM public-transport route relations matched to a SUMO net's bus lanes (any city).

One job: read the ``route=bus`` relations of an OSM XML file, match each one's stop nodes to
bus lanes (:func:`sumo_nets.matching.match_relation`) and write the matched lines, their
``busStop`` additional file and a per-relation report, cached next to the net. Stops that
cannot be matched are reported, never silently dropped. Needed where netconvert's own
public-transport import gives nothing: MoST's ``pt.osm`` lists each relation's stops as nodes
only (no ways), so netconvert drops every stop ("Removed invalid stop").

Lines file format (JSON, ``format = "ebus-lines/1"``)::

    {"format": "ebus-lines/1", "net_file": "<name>.net.xml",
     "stops_file": "<name>.busstops.add.xml",
     "lines": [{"id": "1:SaintRoman", "name": "...", "operator": "...",
                "osm_relation": 2207095, "invented": false,
                "edges": ["e1", "e2", ...], "length_m": 5123.4,
                "stops": [{"id": "...", "edge": "...", "lane": "..._0",
                           "start_pos_m": 10.0, "end_pos_m": 30.0,
                           "name": "...", "osm_node": 123}],
                "unmatched_stops": [{"osm_node": 1, "name": "...",
                                     "reason": "..."}]}]}

``length_m`` is the driven distance from the first stop's position to the last
stop's position along ``edges`` (junction-internal lengths not included).
"""

from __future__ import annotations

import hashlib
import json
import os
import xml.etree.ElementTree as ET
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import pandas as pd

from ecp.errors import InputError
from sumo_nets.matching import MatchedLine, MatchedStop, OsmStop, PtRelation, match_relation
from sumo_nets.osm_import import ImportedNetwork

__all__ = ["MatchedNetwork", "match_pt_relations", "parse_pt_relations", "write_matched_lines"]

#: Bump when the matched-lines output changes (part of the file names' key, with the matching code).
_MATCH_VERSION = b"match-v2"


def parse_pt_relations(pt_osm: os.PathLike | str, route: str = "bus",
                       invented_operators: Collection[str] = ()) -> list[PtRelation]:
    """Read the ``route=<route>`` relations of an OSM XML file.

    Stop members are the ``node`` members whose role starts with ``stop`` or
    ``platform``; members referring to nodes absent from the file are listed in
    ``missing_nodes``. A relation whose operator is in ``invented_operators`` (MoST's
    own lines: ``"MoST"``) is marked ``invented`` (it does not exist in reality).
    """
    path = Path(pt_osm)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{path}: broken OSM XML: {exc}") from None
    nodes: dict[int, OsmStop] = {}
    for n in root.iter("node"):
        tags = {t.get("k"): t.get("v") for t in n.iter("tag")}
        nid = int(n.get("id"))
        nodes[nid] = OsmStop(nid, float(n.get("lon")), float(n.get("lat")), tags.get("name", ""))
    out = []
    for rel in root.iter("relation"):
        tags = {t.get("k"): t.get("v") for t in rel.iter("tag")}
        if tags.get("route") != route:
            continue
        stops, missing = [], []
        for m in rel.iter("member"):
            role = m.get("role") or ""
            if m.get("type") != "node" or not role.startswith(("stop", "platform")):
                continue
            ref = int(m.get("ref"))
            (stops.append(nodes[ref]) if ref in nodes else missing.append(ref))
        operator = tags.get("operator", "")
        out.append(
            PtRelation(
                relation_id=int(rel.get("id")),
                ref=tags.get("ref", rel.get("id")),
                name=tags.get("name", ""),
                operator=operator,
                invented=operator in invented_operators,
                stops=tuple(stops),
                missing_nodes=tuple(missing),
            )
        )
    return out


@dataclass(frozen=True)
class MatchedNetwork:
    """A net plus its matched bus lines.

    Attributes
    ----------
    network : ImportedNetwork
        netconvert's outputs (its stops/ptlines files may be empty).
    busstops_file : Path
        ``busStop`` additional file of the matched stops (``lines`` non-empty).
    lines_file : Path
        Matched lines, JSON format described in the module docstring.
    report : pandas.DataFrame
        One row per relation: line_id, name, operator, invented,
        stops_in_relation, stops_matched, length_m, unmatched.
    """

    network: ImportedNetwork
    busstops_file: Path
    lines_file: Path
    report: pd.DataFrame = field(compare=False)


def _stop_ids(lines: list[MatchedLine]) -> dict[tuple[int, str], str]:
    """Stable busStop id per (osm node, lane); suffix only where a node has several lanes."""
    lanes: dict[int, list[str]] = {}
    for ml in lines:
        for s in ml.stops:
            lanes.setdefault(s.osm_node, [])
            if s.lane not in lanes[s.osm_node]:
                lanes[s.osm_node].append(s.lane)
    ids = {}
    for node, ls in lanes.items():
        for i, lane in enumerate(sorted(ls)):
            ids[(node, lane)] = f"stop{node}" if len(ls) == 1 else f"stop{node}_{i}"
    return ids


def write_matched_lines(lines: list[MatchedLine], net_name: str, busstops: Path, lines_file: Path) -> None:
    """Write the ``busStop`` file and the ``ebus-lines/1`` JSON of matched lines."""
    ids = _stop_ids(lines)
    served: dict[str, set[str]] = {}
    placed: dict[str, MatchedStop] = {}
    for ml in lines:
        for s in ml.stops:
            sid = ids[(s.osm_node, s.lane)]
            served.setdefault(sid, set()).add(ml.relation.ref)
            placed[sid] = s
    rows = ['<?xml version="1.0" encoding="UTF-8"?>', "<additional>"]
    for sid in sorted(placed):
        s = placed[sid]
        # sumo rejects empty attributes: an unnamed stop gets no name attribute.
        name = f" name={quoteattr(s.name)}" if s.name else ""
        rows.append(
            f'    <busStop id={quoteattr(sid)}{name} lane={quoteattr(s.lane)} '
            f'startPos="{s.start_pos_m:.2f}" endPos="{s.end_pos_m:.2f}" friendlyPos="true" '
            f'lines={quoteattr(" ".join(sorted(served[sid])))}/>'
        )
    rows.append("</additional>")
    busstops.write_text("\n".join(rows) + "\n", encoding="utf-8")
    doc = {
        "format": "ebus-lines/1",
        "net_file": f"{net_name}.net.xml",
        "stops_file": busstops.name,
        "lines": [
            {
                "id": ml.relation.ref,
                "name": ml.relation.name,
                "operator": ml.relation.operator,
                "osm_relation": ml.relation.relation_id,
                "invented": ml.relation.invented,
                "edges": list(ml.edges),
                "length_m": ml.length_m,
                "stops": [
                    {
                        "id": ids[(s.osm_node, s.lane)], "edge": s.edge, "lane": s.lane,
                        "start_pos_m": s.start_pos_m, "end_pos_m": s.end_pos_m,
                        "name": s.name, "osm_node": s.osm_node,
                    }
                    for s in ml.stops
                ],
                "unmatched_stops": [
                    {"osm_node": n, "name": nm, "reason": r} for n, nm, r in ml.unmatched
                ],
            }
            for ml in lines
        ],
    }
    lines_file.write_text(json.dumps(doc, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")


def _report(lines: list[MatchedLine]) -> pd.DataFrame:
    return pd.DataFrame(
        [
            {
                "line_id": ml.relation.ref,
                "name": ml.relation.name,
                "operator": ml.relation.operator,
                "invented": ml.relation.invented,
                "stops_in_relation": len(ml.relation.stops) + len(ml.relation.missing_nodes),
                "stops_matched": len(ml.stops),
                "length_m": ml.length_m,
                "unmatched": "; ".join(f"{n} {nm}: {r}".strip() for n, nm, r in ml.unmatched),
            }
            for ml in lines
        ]
    )


def _key(pt_osm: Path, invented_operators: Collection[str]) -> str:
    """The matched files' key: the relations' bytes, the invented operators and the matching code."""
    here = Path(__file__).parent
    parts = [pt_osm.read_bytes(), _MATCH_VERSION, "|".join(sorted(invented_operators)).encode(),
             Path(__file__).read_bytes(), (here / "matching.py").read_bytes()]
    return hashlib.sha256(b"".join(hashlib.sha256(p).digest() for p in parts)).hexdigest()[:16]


def match_pt_relations(network: ImportedNetwork, pt_osm: os.PathLike | str, name: str,
                       invented_operators: Collection[str] = ()) -> MatchedNetwork:
    """Match the bus relations of ``pt_osm`` to ``network``'s lanes (cached next to its net).

    The files ``<name>.busstops.<key>.add.xml``, ``<name>.lines.<key>.json`` and
    ``<name>.lines.<key>.csv`` (the report) go to the net's folder, each published by a
    rename; ``<key>`` hashes ``pt_osm``, ``invented_operators`` and the matching code.
    """
    pt_osm = Path(pt_osm)
    entry = network.net_file.parent
    key = _key(pt_osm, invented_operators)
    busstops = entry / f"{name}.busstops.{key}.add.xml"
    lines_file = entry / f"{name}.lines.{key}.json"
    report_file = entry / f"{name}.lines.{key}.csv"
    if not (busstops.is_file() and lines_file.is_file() and report_file.is_file()):
        import sumolib

        net = sumolib.net.readNet(str(network.net_file))
        matched = [match_relation(net, r) for r in parse_pt_relations(pt_osm, invented_operators=invented_operators)]
        tmp = [p.with_suffix(p.suffix + ".tmp") for p in (busstops, lines_file, report_file)]
        write_matched_lines(matched, name, tmp[0], tmp[1])
        _report(matched).to_csv(tmp[2], index=False)
        for t, p in zip(tmp, (busstops, lines_file, report_file)):
            t.replace(p)
    report = pd.read_csv(report_file, keep_default_na=False)
    return MatchedNetwork(network, busstops, lines_file, report)
