"""Stop-to-lane matching and routing through matched stops (any city).

One job: place an ordered list of stops (lon/lat) on the bus lanes of a SUMO net and route a
bus through them. Each stop's candidates are the rightmost bus-permitted lane of every edge
within 25, 50 or 100 m (the first radius with any); a Viterbi over the candidates of
consecutive stops, with bounded Dijkstra bus paths between them and a penalty for the
stop-to-lane offset, picks the cheapest consistent chain. A stop with no candidate or no bus
path from the previous one is left out and reported with its reason.
Used by :mod:`sumo_nets.pt_relations` (OSM route relations), :mod:`sumo_nets.patterns` and
:mod:`sumo_nets.gtfs_vehicles` (GTFS).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

from ecp.errors import InputError

__all__ = ["MatchedLine", "MatchedStop", "OsmStop", "PtRelation", "STOP_LENGTH_M", "match_relation"]

STOP_LENGTH_M = 20.0
_SEARCH_RADII_M = (25.0, 50.0, 100.0)
_LATERAL_PENALTY = 5.0  # metres of driving that 1 m of stop-to-lane offset costs
_MIN_LANE_LENGTH_M = 5.0


@dataclass(frozen=True)
class OsmStop:
    """A stop node of a route relation (WGS84 degrees)."""

    node_id: int
    lon_deg: float
    lat_deg: float
    name: str

    def __post_init__(self) -> None:
        if not (-180.0 <= self.lon_deg <= 180.0 and -90.0 <= self.lat_deg <= 90.0):
            raise InputError(f"OsmStop {self.node_id}: lon/lat out of range")


@dataclass(frozen=True)
class PtRelation:
    """One OSM ``route=bus`` relation with its ordered stop nodes.

    ``invented`` is true for MoST's own lines (operator "MoST"), which do not
    exist in reality.
    """

    relation_id: int
    ref: str
    name: str
    operator: str
    invented: bool
    stops: tuple[OsmStop, ...]
    missing_nodes: tuple[int, ...] = ()


@dataclass(frozen=True)
class MatchedStop:
    """A stop placed on a lane (positions in metres from the lane start)."""

    osm_node: int
    name: str
    edge: str
    lane: str
    pos_m: float
    start_pos_m: float
    end_pos_m: float
    offset_m: float


@dataclass(frozen=True)
class MatchedLine:
    """A relation routed through its matched stops."""

    relation: PtRelation
    edges: tuple[str, ...]
    stops: tuple[MatchedStop, ...]
    unmatched: tuple[tuple[int, str, str], ...]  # (osm_node, name, reason)
    length_m: float


@dataclass
class _Cand:
    edge: object
    lane: object
    pos_m: float
    offset_m: float


def _candidates(net, stop: OsmStop) -> list[_Cand]:
    x, y = net.convertLonLat2XY(stop.lon_deg, stop.lat_deg)
    for radius in _SEARCH_RADII_M:
        best: dict[str, _Cand] = {}
        for lane, dist in net.getNeighboringLanes(x, y, r=radius, includeJunctions=False):
            edge = lane.getEdge()
            if edge.getFunction() or not lane.allows("bus"):
                continue
            if lane.getLength() < _MIN_LANE_LENGTH_M:
                continue
            pos, offset = lane.getClosestLanePosAndDist((x, y))
            old = best.get(edge.getID())
            # Buses stop on the rightmost lane they may use.
            if old is None or lane.getIndex() < old.lane.getIndex():
                best[edge.getID()] = _Cand(edge, lane, float(pos), float(offset))
        if best:
            return sorted(best.values(), key=lambda c: (c.offset_m, c.edge.getID()))
    return []


def _bus_paths(src_edge, targets: set[str], max_cost_m: float) -> dict[str, tuple[float, list]]:
    """Bounded Dijkstra from the end of ``src_edge`` to the start of targets.

    Returns ``{target_id: (cost_m, [edges after src up to and incl. target])}``.
    """
    dist = {src_edge.getID(): 0.0}
    prev: dict[str, object] = {}
    heap = [(0.0, 0, src_edge)]
    found: dict[str, tuple[float, list]] = {}
    counter = 1
    settled = set()
    while heap and len(found) < len(targets):
        d, _, edge = heapq.heappop(heap)
        eid = edge.getID()
        if eid in settled:
            continue
        settled.add(eid)
        nd_base = d if edge is src_edge else d + edge.getLength()
        if edge is not src_edge and eid in targets:
            path, cur = [], edge
            while cur is not src_edge:
                path.append(cur)
                cur = prev[cur.getID()]
            found[eid] = (d, path[::-1])
        if nd_base > max_cost_m:
            continue
        for nxt in edge.getAllowedOutgoing("bus"):
            nid = nxt.getID()
            if nxt.getFunction():
                continue
            # The source edge may be re-entered (loop back to an earlier pos).
            if nid == src_edge.getID() and src_edge.getID() in targets:
                key_d = nd_base
                if src_edge.getID() not in found or key_d < found[src_edge.getID()][0]:
                    path, cur = [], edge
                    while cur is not src_edge:
                        path.append(cur)
                        cur = prev[cur.getID()]
                    found[src_edge.getID()] = (key_d, path[::-1] + [src_edge])
                continue
            if nid not in dist or nd_base < dist[nid]:
                dist[nid] = nd_base
                prev[nid] = edge
                heapq.heappush(heap, (nd_base, counter, nxt))
                counter += 1
    return found


def _place(c: _Cand, osm: OsmStop) -> MatchedStop:
    lane_len = c.lane.getLength()
    length = min(STOP_LENGTH_M, lane_len)
    start = min(max(0.0, c.pos_m - length / 2.0), lane_len - length)
    return MatchedStop(
        osm_node=osm.node_id, name=osm.name, edge=c.edge.getID(), lane=c.lane.getID(),
        pos_m=round(c.pos_m, 2), start_pos_m=round(start, 2),
        end_pos_m=round(start + length, 2), offset_m=round(c.offset_m, 2),
    )


def match_relation(net, relation: PtRelation) -> MatchedLine:
    """Match a relation's stops to bus lanes and route through them in order.

    Parameters
    ----------
    net : sumolib.net.Net
        Network read with :func:`sumolib.net.readNet`.
    relation : PtRelation

    Returns
    -------
    MatchedLine
        ``unmatched`` names every stop left out and why.
    """
    unmatched: list[tuple[int, str, str]] = [
        (n, "", "node missing from the OSM file") for n in relation.missing_nodes
    ]
    # Viterbi layers: each state is (cost, cand, stop, back_state, path_edges).
    layers: list[list[tuple]] = []
    last_xy = None
    for stop in relation.stops:
        cands = _candidates(net, stop)
        if not cands:
            unmatched.append((stop.node_id, stop.name,
                              f"no bus lane within {_SEARCH_RADII_M[-1]:.0f} m"))
            continue
        xy = net.convertLonLat2XY(stop.lon_deg, stop.lat_deg)
        if not layers:
            layers.append([(_LATERAL_PENALTY * c.offset_m, c, stop, None, []) for c in cands])
            last_xy = xy
            continue
        crow_m = math.dist(xy, last_xy)
        max_cost = 3.0 * crow_m + 1500.0
        targets = {c.edge.getID() for c in cands}
        new_states = []
        best_in: dict[int, tuple] = {}
        for si, (cost, pc, _, _, _) in enumerate(layers[-1]):
            paths = _bus_paths(pc.edge, targets, max_cost)
            for ci, c in enumerate(cands):
                if c.edge is pc.edge and c.pos_m >= pc.pos_m:
                    step, edges = c.pos_m - pc.pos_m, []
                elif c.edge.getID() in paths:
                    d, edges = paths[c.edge.getID()]
                    step = pc.edge.getLength() - pc.pos_m + d + c.pos_m
                else:
                    continue
                if step > max_cost:
                    continue
                total = cost + step + _LATERAL_PENALTY * c.offset_m
                if ci not in best_in or total < best_in[ci][0]:
                    best_in[ci] = (total, c, stop, si, edges)
        for ci in sorted(best_in):
            new_states.append(best_in[ci])
        if not new_states:
            unmatched.append((stop.node_id, stop.name,
                              "no bus path from the previous matched stop"))
            continue
        layers.append(new_states)
        last_xy = xy

    if not layers:
        return MatchedLine(relation, (), (), tuple(unmatched), 0.0)
    # Back-trace the cheapest final state.
    si = min(range(len(layers[-1])), key=lambda i: layers[-1][i][0])
    chain = []
    for layer in reversed(layers):
        state = layer[si]
        chain.append(state)
        si = state[3]
    chain.reverse()
    first = chain[0][1]
    edges = [first.edge]
    length_m = -first.pos_m
    for _, c, _, _, path in chain[1:]:
        for e in path:
            length_m += edges[-1].getLength()
            edges.append(e)
    length_m += chain[-1][1].pos_m
    stops = tuple(_place(c, stop) for _, c, stop, _, _ in chain)
    order = {s.node_id: i for i, s in enumerate(relation.stops)}
    unmatched.sort(key=lambda u: order.get(u[0], -1))
    return MatchedLine(
        relation=relation,
        edges=tuple(e.getID() for e in edges),
        stops=stops,
        unmatched=tuple(unmatched),
        length_m=round(length_m, 1),
    )
