"""Round-trip bus lines of a built-in network from matched OSM relations (any city).

One job: a real line is mapped as two OSM relations, one per direction
(:mod:`sumo_nets.pt_relations` matches them to lanes); the co-simulation drives a round trip
from a terminal back to it. :func:`round_trip` joins a :class:`RoundTripSpec`'s two directions
(the least-cost bus path where one does not end where the other starts, at most
``max_connection_m``) and closes the trip at its terminal; :func:`round_trip_network` makes the
:class:`sumo_nets.build.NetworkSpec` of all of a city's round trips.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ecp.errors import InputError
from sumo_nets.build import LineSpec, NetworkSpec, StopSpec
from sumo_nets.pt_relations import MatchedNetwork
from sumo_nets.roundtrip import _join as join_pieces

__all__ = ["RoundTripSpec", "round_trip", "round_trip_network"]


@dataclass(frozen=True)
class RoundTripSpec:
    """How a real line's round trip is made from two OSM relations (one per direction).

    The trip is ``outbound`` then ``inbound``; where the end of one direction is not the
    start of the other, the least-cost bus path between the two stops joins them.
    ``terminal`` says where the trip starts and ends (buses lay over and charge there):
    ``"outbound_first"`` (the outbound's first stop) or ``"inbound_last"``.
    """

    line_id: str
    outbound: str
    inbound: str
    terminal: str
    why: str

    def __post_init__(self) -> None:
        if self.terminal not in ("outbound_first", "inbound_last"):
            raise InputError(f"RoundTripSpec {self.line_id}: terminal must be 'outbound_first' or "
                             f"'inbound_last', got {self.terminal!r}")


def _join(net, edges: list[str], stops: list[dict], nxt_edges: list[str], nxt_stops: list[dict],
          max_connection_m: float, where: str) -> tuple[list[str], list[dict], float]:
    """Append a direction (or a lone stop) to a round trip (:func:`sumo_nets.roundtrip._join`,
    at most ``max_connection_m`` of connection); returns (edges, stops, connection m)."""
    try:
        return join_pieces(net, edges, stops, nxt_edges, nxt_stops, max_connection_m)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def round_trip(net, rt: RoundTripSpec, by_ref: dict, max_connection_m: float,
               city: str) -> tuple[list[str], list[dict], list[float]]:
    """Edges and stop calls of one round trip (terminal first and last) and its connection lengths, m.

    ``by_ref`` maps a relation's ref to its matched line (``ebus-lines/1`` dict); ``city``
    names the network in messages.
    """
    for ref in (rt.outbound, rt.inbound):
        if ref not in by_ref:
            raise InputError(f"{city} line {rt.line_id}: relation {ref!r} not in pt.osm")
        if by_ref[ref]["unmatched_stops"]:
            raise InputError(f"{city} line {rt.line_id}: relation {ref!r} has unmatched stops")
    a, b = by_ref[rt.outbound], by_ref[rt.inbound]
    where = f"{city} line {rt.line_id}"
    edges, stops, c1 = _join(net, list(a["edges"]), list(a["stops"]), list(b["edges"]), list(b["stops"]),
                             max_connection_m, where)
    if rt.terminal == "outbound_first":
        term = a["stops"][0]
        edges, stops, c2 = _join(net, edges, stops, [term["edge"]], [term], max_connection_m, where)
        return edges, stops, [c1, c2]
    term = b["stops"][-1]
    edges, stops, c0 = _join(net, [term["edge"]], [term], edges, stops, max_connection_m, where)
    return edges, stops, [c0, c1]


def round_trip_network(name: str, description: str, matched: MatchedNetwork, round_trips: Sequence[RoundTripSpec],
                       *, city: str, dwell_s: float, max_connection_m: float, source_file: Path,
                       extra_inputs: Sequence[Path], source_net: str) -> NetworkSpec:
    """The :class:`NetworkSpec` of ``round_trips`` on a matched network (routed lines).

    Each stop is named by its OSM name (or ``OSM node <id>``); a line is named by its
    outbound relation's name with ``→`` made ``↔``, and its description gives both relations,
    the terminal, the spec's ``why`` and the connection lengths.
    """
    import sumolib

    doc = json.loads(matched.lines_file.read_text(encoding="utf-8"))
    by_ref = {ln["id"]: ln for ln in doc["lines"]}
    net = sumolib.net.readNet(str(matched.network.net_file), withInternal=True)
    stop_specs: dict[str, StopSpec] = {}
    lines = []
    for rt in round_trips:
        edges, stops, conns = round_trip(net, rt, by_ref, max_connection_m, city)
        for s in stops:
            stop_specs.setdefault(s["id"], StopSpec(s["id"], s["name"] or f"OSM node {s['osm_node']}", s["edge"],
                                                    s["end_pos_m"], round(s["end_pos_m"] - s["start_pos_m"], 2)))
        a, b = by_ref[rt.outbound], by_ref[rt.inbound]
        term = stops[0]
        line_name = a["name"].replace("→", "↔")
        desc = (f"{a['name']} + {b['name']}; terminal {term['name']}; {rt.why} "
                f"(connections {', '.join(f'{c:.0f} m' for c in conns)})")
        lines.append(LineSpec(rt.line_id, line_name, desc, tuple(edges), tuple(s["id"] for s in stops), term["id"],
                              term["id"], dwell_s))
    stop_list = tuple(stop_specs[k] for k in sorted(stop_specs))
    return NetworkSpec(name, description, matched.network.net_file, stop_list, tuple(lines), source_file,
                       routed=True, extra_inputs=tuple(extra_inputs), source_net=source_net)
