"""GTFS trip patterns clipped to an extract and routed on its SUMO net.

One job: from the bus trips of one service day, the patterns a net can carry. A trip's stops
inside the net that have a bus lane near them (:func:`sumo_nets.matching._candidates`) form runs;
the longest run of every trip (at least two stops) is its clipped pattern (so a trip leaving
and re-entering the extract keeps its longest inside part). Trips of one route and direction
with the same clipped stops share one :class:`Pattern`, which is routed once through its stops
with the Viterbi matching of :func:`sumo_nets.matching.match_relation`; a stop that cannot be
routed is dropped and the longest routable stretch kept. Every stop left out is recorded with
its reason, and the GTFS shape (where the feed has one) gives the length the built route is
compared with.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from sumo_nets.service import longest_runs
from sumo_nets.matching import _SEARCH_RADII_M, OsmStop, PtRelation, _candidates, match_relation

__all__ = ["Pattern", "driven_length_m", "inside_stops", "lonlat_to_xy", "route_patterns", "follow_shape", "set_shape_lengths", "shape_positions_m", "sumo_id"]

#: Reasons a stop of a trip is not part of its built pattern.
OUTSIDE = "outside the OSM extract"
NO_LANE = f"no bus lane within {_SEARCH_RADII_M[-1]:.0f} m"
CUT = "cut off: beyond a stop outside the extract or without a bus lane"
NO_PATH = "no bus path from the previous placed stop"


def sumo_id(text: str) -> str:
    """``text`` as a SUMO id (no blanks, '|', ';' or ',')."""
    return re.sub(r"[^A-Za-z0-9_.:#+-]", "_", str(text))


@dataclass
class Pattern:
    """One clipped trip pattern of a route and direction, routed on the net.

    Attributes
    ----------
    pattern_id : SUMO-safe id (``<route short name>_<direction>_<k>``).
    route_id, route_short_name : the GTFS route.
    direction_id : GTFS direction (-1 where the feed has none).
    run_stop_ids : the trips' longest inside run (GTFS stop ids).
    stop_ids : the stops the built route serves (a sub-run of ``run_stop_ids``).
    offset : index of ``stop_ids[0]`` in ``run_stop_ids``.
    trip_ids : the day's trips of this pattern.
    full_stop_ids : the whole GTFS stop sequence of the first of them.
    shape_id : the most common GTFS shape of the trips ('' if none).
    matched : the routed line (``sumo_nets.matching.MatchedLine``) or None.
    dropped : stops of ``full_stop_ids`` left out: dicts stop_id, stop_name, reason.
    busstop_ids : ``<busStop>`` id of every stop served.
    shape_length_m : GTFS shape length between the first and last served stop (NaN: no shape).
    """

    pattern_id: str
    route_id: str
    route_short_name: str
    direction_id: int
    run_stop_ids: tuple[str, ...]
    trip_ids: list[str]
    first_rows: list[int]
    full_stop_ids: tuple[str, ...]
    shape_id: str = ""
    stop_ids: tuple[str, ...] = ()
    offset: int = 0
    matched: object = None
    dropped: list[dict] = field(default_factory=list)
    busstop_ids: tuple[str, ...] = ()
    shape_length_m: float = math.nan

    built_length_m: float = math.nan  #: driven length first to last served stop, junctions included, m
    shape_followed: bool = False  #: re-routed through the shape's way points (:func:`follow_shape`)


def lonlat_to_xy(net, lon_deg: np.ndarray, lat_deg: np.ndarray) -> np.ndarray:
    """(n, 2) net coordinates, m, of lon/lat arrays (one vectorised projection call)."""
    if len(lon_deg) == 0:
        return np.zeros((0, 2))
    x, y = net.convertLonLat2XY(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
    return np.column_stack([np.asarray(x, float), np.asarray(y, float)])


def _why_no_lane(net, x_m: float, y_m: float) -> str:
    """:data:`NO_LANE` with what is there instead: the nearest lane of any class, or no road."""
    near = [(d, ln) for ln, d in net.getNeighboringLanes(x_m, y_m, r=_SEARCH_RADII_M[-1], includeJunctions=False)
            if not ln.getEdge().getFunction()]
    if not near:
        return f"{NO_LANE} (no road of the net within {_SEARCH_RADII_M[-1]:.0f} m: check the extract and netconvert's type map)"
    d, ln = min(near, key=lambda t: (t[0], t[1].getID()))
    return (f"{NO_LANE} (nearest lane {ln.getID()} of type {ln.getEdge().getType() or '?'} at {d:.0f} m does not "
            f"allow buses: check its OSM access tags)")


def inside_stops(net, feed_stops: pd.DataFrame) -> pd.DataFrame:
    """Feed stops inside the net boundary: stop_id, stop_name, lon/lat, x_m, y_m, placeable, reason."""
    s = feed_stops
    xy = lonlat_to_xy(net, s["stop_lon_deg"].to_numpy(float), s["stop_lat_deg"].to_numpy(float))
    xmin, ymin, xmax, ymax = net.getBoundary()
    inside = (xy[:, 0] >= xmin) & (xy[:, 0] <= xmax) & (xy[:, 1] >= ymin) & (xy[:, 1] <= ymax)
    out = s.loc[inside, ["stop_id", "stop_name", "stop_lon_deg", "stop_lat_deg"]].copy()
    out["x_m"], out["y_m"] = xy[inside, 0].round(2), xy[inside, 1].round(2)
    ok = [bool(_candidates(net, OsmStop(i, r.stop_lon_deg, r.stop_lat_deg, r.stop_name)))
          for i, r in enumerate(out.itertuples(index=False))]
    out["placeable"] = ok
    out["reason"] = ["" if k else _why_no_lane(net, x, y) for k, x, y in zip(ok, out["x_m"], out["y_m"])]
    return out.sort_values("stop_id", ignore_index=True)


def _group(seq: pd.DataFrame, runs: pd.DataFrame, trips: pd.DataFrame) -> list[Pattern]:
    ids = seq["stop_id"].to_numpy()
    trip_col = seq["trip_id"].to_numpy()
    bounds = np.flatnonzero(np.r_[True, trip_col[1:] != trip_col[:-1], True])
    span = {trip_col[a]: (a, b) for a, b in zip(bounds[:-1], bounds[1:])}  # seq is sorted by trip
    route = dict(zip(trips["trip_id"], trips["route_id"]))
    short = dict(zip(trips["trip_id"], trips["route_short_name"].astype(str)))
    dirs = dict(zip(trips["trip_id"], trips["direction_id"]))
    groups: dict[tuple, Pattern] = {}
    for trip_id, first, n in runs.itertuples(index=False):
        d = int(dirs[trip_id]) if pd.notna(dirs[trip_id]) else -1
        key = (route[trip_id], d, tuple(ids[first:first + n]))
        if key not in groups:
            a, b = span[trip_id]
            groups[key] = Pattern("", route[trip_id], short[trip_id], d, key[2], [], [], tuple(ids[a:b]))
        groups[key].trip_ids.append(trip_id)
        groups[key].first_rows.append(int(first))
    pats = sorted(groups.values(), key=lambda p: (p.route_id, p.direction_id, -len(p.trip_ids), p.run_stop_ids))
    count: Counter = Counter()
    for p in pats:
        base = sumo_id(f"{p.route_short_name or p.route_id}_{max(p.direction_id, 0)}")
        p.pattern_id = f"{base}_{count[base]}"
        count[base] += 1
    return pats


def _route_one(net, p: Pattern, stop_info: pd.DataFrame) -> None:
    """Route ``p`` through its run; shrink to the longest routable stretch where a stop fails."""
    offset, sub = 0, p.run_stop_ids
    while len(sub) >= 2:
        rel = PtRelation(0, "", "", "", False, tuple(
            OsmStop(i, float(stop_info.at[sid, "stop_lon_deg"]), float(stop_info.at[sid, "stop_lat_deg"]),
                    str(stop_info.at[sid, "stop_name"])) for i, sid in enumerate(sub)))
        ml = match_relation(net, rel)
        if not ml.unmatched and len(ml.stops) == len(sub):
            p.offset, p.stop_ids, p.matched = offset, sub, ml
            return
        bad = sorted({u[0] for u in ml.unmatched})
        for b in bad:
            reason = next(u[2] for u in ml.unmatched if u[0] == b)
            p.dropped.append({"stop_id": sub[b], "reason": reason})
        cuts = [-1, *bad, len(sub)]
        a, b = max(((cuts[k] + 1, cuts[k + 1]) for k in range(len(cuts) - 1)),
                   key=lambda ab: (ab[1] - ab[0], -ab[0]))
        offset, sub = offset + a, sub[a:b]
    p.stop_ids, p.matched = (), None


def _explain(p: Pattern, inside: set[str], placeable: set[str], names: pd.Series, reasons: pd.Series) -> None:
    """Reasons for every stop of the full sequence that the built pattern does not serve."""
    routed_fail = {d["stop_id"]: d["reason"] for d in p.dropped}
    served = set(p.stop_ids)
    out = []
    for sid in p.full_stop_ids:
        if sid in served:
            continue
        if sid not in inside:
            reason = OUTSIDE
        elif sid not in placeable:
            reason = str(reasons.get(sid, NO_LANE))
        elif sid in routed_fail:
            reason = routed_fail[sid]
        else:
            reason = CUT
        out.append({"stop_id": sid, "stop_name": str(names.get(sid, "")), "reason": reason})
    p.dropped = out


def driven_length_m(net, edges, start_pos_m: float, end_pos_m: float) -> float:
    """Length a bus drives along ``edges`` from ``start_pos_m`` on the first to ``end_pos_m`` on the
    last, junction-internal lanes included (the matcher's length leaves them out), m.

    ``net`` must be read with ``withInternal=True``.
    """
    total = -start_pos_m + end_pos_m
    for a, b in zip(edges, edges[1:]):
        ea, eb = net.getEdge(a), net.getEdge(b)
        total += ea.getLength()
        conns = [c for c in ea.getConnections(eb) if c.getFromLane().allows("bus") and c.getToLane().allows("bus")]
        via = conns[0].getViaLaneID() if conns else ""
        while via:
            lane = net.getLane(via)
            total += lane.getLength()
            outs = lane.getOutgoing()
            via = outs[0].getViaLaneID() if outs else ""
    return total


def _arc(shape_xy: np.ndarray):
    p0, d = shape_xy[:-1], np.diff(shape_xy, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    return p0, d, seg, np.concatenate([[0.0], np.cumsum(seg)])


def shape_positions_m(shape_xy: np.ndarray, points_xy) -> np.ndarray:
    """Arc positions along a polyline of points in order, each projected at or after the previous, m."""
    p0, d, seg, cum = _arc(shape_xy)
    out, lo = [], 0.0
    for pt in points_xy:
        t = np.clip(((pt[0] - p0[:, 0]) * d[:, 0] + (pt[1] - p0[:, 1]) * d[:, 1]) / np.maximum(seg ** 2, 1e-12), 0, 1)
        s = cum[:-1] + t * seg
        dist = np.hypot(p0[:, 0] + t * d[:, 0] - pt[0], p0[:, 1] + t * d[:, 1] - pt[1])
        lo = float(s[int(np.argmin(np.where(s >= lo - 1e-6, dist, np.inf)))])
        out.append(lo)
    return np.asarray(out)


def _shape_length(shape_xy: np.ndarray, a_xy, b_xy) -> float:
    """Arc length along a polyline between the projections of two points (b after a), m."""
    if len(shape_xy) < 2:
        return math.nan
    sa, sb = shape_positions_m(shape_xy, [a_xy, b_xy])
    return float(sb - sa)


#: A built pattern whose length differs from its shape's by more than this share is re-routed
#: through the shape's midpoints between its stops, and the closer of the two is kept.
SHAPE_TOLERANCE = 0.15


def follow_shape(net, p: Pattern, stop_info: pd.DataFrame, shape_xy: np.ndarray) -> bool:
    """Re-route ``p`` through way points at the shape's midpoint between each pair of stops.

    The way points are matched like stops (bus lanes near them, Viterbi) and then dropped, so
    the path between two stops follows the streets the shape takes rather than the shortest
    ones. Kept only when every stop and way point matches and the driven length comes closer
    to the shape length. Returns True when the route was replaced.
    """
    xy = [(float(stop_info.at[s, "x_m"]), float(stop_info.at[s, "y_m"])) for s in p.stop_ids]
    pos = shape_positions_m(shape_xy, xy)
    _, _, _, cum = _arc(shape_xy)
    mid = (pos[:-1] + pos[1:]) / 2.0
    wx, wy = np.interp(mid, cum, shape_xy[:, 0]), np.interp(mid, cum, shape_xy[:, 1])
    pts = []
    for k, sid in enumerate(p.stop_ids):
        lon, lat = float(stop_info.at[sid, "stop_lon_deg"]), float(stop_info.at[sid, "stop_lat_deg"])
        pts.append(OsmStop(2 * k, lon, lat, str(stop_info.at[sid, "stop_name"])))
        if k < len(mid):
            wlon, wlat = net.convertXY2LonLat(float(wx[k]), float(wy[k]))
            pts.append(OsmStop(2 * k + 1, float(wlon), float(wlat), "shape way point"))
    ml = match_relation(net, PtRelation(0, "", "", "", False, tuple(pts)))
    if ml.unmatched or len(ml.stops) != len(pts):
        return False
    stops = ml.stops[::2]
    length = driven_length_m(net, ml.edges, stops[0].pos_m, stops[-1].pos_m)
    if abs(length - p.shape_length_m) >= abs(p.built_length_m - p.shape_length_m):
        return False
    p.matched = dataclasses.replace(ml, stops=stops, length_m=round(length, 1))
    p.built_length_m = round(length, 1)
    p.shape_followed = True
    return True


def route_patterns(net, seq: pd.DataFrame, day_trips: pd.DataFrame, stops: pd.DataFrame,
                   shape_of_trip: pd.Series, max_routes: int | None = None
                   ) -> tuple[list[Pattern], pd.DataFrame, list[str]]:
    """Clip, group and route the day's trips.

    Parameters
    ----------
    net : sumolib.net.Net (read with ``withInternal=True``)
    seq : stop sequences of the day's trips, sorted by (trip_id, stop_sequence).
    day_trips : the day's trips (trip_id, route_id, route_short_name, direction_id).
    stops : :func:`inside_stops`.
    shape_of_trip : trip_id -> shape_id.
    max_routes : route at most this many routes, those with the most trip stops inside
        (sum over their clipped trips of the run length; ties by route_id); None: all.

    Returns
    -------
    patterns : every clipped pattern (``matched`` None where nothing could be routed).
    unclipped : per route, trips with no run of two placeable stops inside: route_id, n_trips.
    skipped : route_ids left out by ``max_routes``.
    """
    seq = seq.reset_index(drop=True)
    placeable = set(stops.loc[stops["placeable"], "stop_id"])
    runs = longest_runs(seq, seq["stop_id"].isin(placeable).to_numpy())
    runs = runs[runs["n_stops"] >= 2]
    lost = day_trips[~day_trips["trip_id"].isin(set(runs["trip_id"]))]
    unclipped = lost.groupby("route_id").size().rename("n_trips").reset_index()
    pats = _group(seq, runs, day_trips)
    score: Counter = Counter()
    for p in pats:
        score[p.route_id] += len(p.trip_ids) * len(p.run_stop_ids)
    ranked = sorted(score, key=lambda r: (-score[r], r))
    skipped = ranked[max_routes:] if max_routes is not None else []
    pats = [p for p in pats if p.route_id not in set(skipped)]
    info = stops.set_index("stop_id")
    inside = set(stops["stop_id"])
    shape_of = shape_of_trip.to_dict()
    for p in pats:
        _route_one(net, p, info)
        _explain(p, inside, placeable, info["stop_name"], info["reason"])
        shapes = Counter(shape_of.get(t, "") for t in p.trip_ids)
        p.shape_id = shapes.most_common(1)[0][0] if shapes else ""
        if p.matched is not None:
            st = p.matched.stops
            p.built_length_m = round(driven_length_m(net, p.matched.edges, st[0].pos_m, st[-1].pos_m), 1)
    return pats, unclipped, skipped


def set_shape_lengths(net, pats: list[Pattern], stops: pd.DataFrame, shape_xy: dict[str, np.ndarray]) -> None:
    """``shape_length_m`` of every built pattern whose shape is in ``shape_xy`` (net x/y, m); a
    pattern off its shape by more than :data:`SHAPE_TOLERANCE` is re-routed along it
    (:func:`follow_shape`)."""
    info = stops.set_index("stop_id")
    for p in pats:
        if p.matched is not None and p.shape_id in shape_xy:
            a, b = p.stop_ids[0], p.stop_ids[-1]
            p.shape_length_m = round(_shape_length(shape_xy[p.shape_id], (info.at[a, "x_m"], info.at[a, "y_m"]),
                                                   (info.at[b, "x_m"], info.at[b, "y_m"])), 1)
            if p.shape_length_m > 0 and abs(p.built_length_m / p.shape_length_m - 1.0) > SHAPE_TOLERANCE:
                follow_shape(net, p, info, shape_xy[p.shape_id])
