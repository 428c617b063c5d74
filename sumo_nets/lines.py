"""Bus lines of a built network and their conversion to ECP routes.

One job: a line's round trip as data (:class:`BusLine`), and as the polyline
the on-line energy prediction needs: vertices in net coordinates along the
lanes a bus drives (junction-internal lanes included, so the polyline is
continuous), the speed limit of each segment, the distances of the stops, and
for every route edge its start distance so SUMO's (route index, lane position)
maps to a distance along the route.

The polyline runs from the departure terminal's ``endPos`` on the first edge
to the arrival terminal's ``endPos`` on the last edge, which is where a bus
departs and arrives in SUMO, so its length equals SUMO's route length.
Inside a junction the speed limit is that of the lane entering it: the speed
SUMO puts on internal lanes already contains a turn-speed reduction, and the
ECP derives corner speeds from curvature itself.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ecp import Projection, Route
from ecp.errors import InputError

if TYPE_CHECKING:  # only for annotations; build.py imports this module
    from sumo_nets.build import BuiltNetwork

__all__ = [
    "BusLine",
    "BusStop",
    "EdgeOffsets",
    "LinePolyline",
    "edge_offsets",
    "line_polyline",
    "path_polyline",
    "line_route",
    "load_lines",
]

_VCLASS = "bus"
# Consecutive vertices closer than this are merged (zero-length joins between lanes), m.
_MIN_SEGMENT_M = 1e-3


@dataclass(frozen=True)
class BusStop:
    """One call of a line at a stop.

    Attributes
    ----------
    stop_id, name : str
        The ``<busStop>`` id and its name.
    edge_id, lane_id : str
        Where the stop is; the lane is the rightmost lane allowing buses.
    start_pos_m, end_pos_m : float
        Extent of the stop on the lane, m (SUMO lane positions).
    route_index : int
        Index of the stop's edge in the line's edge list.
    """

    stop_id: str
    name: str
    edge_id: str
    lane_id: str
    start_pos_m: float
    end_pos_m: float
    route_index: int

    def __post_init__(self) -> None:
        if not 0 <= self.start_pos_m < self.end_pos_m:
            raise InputError(f"stop {self.stop_id!r}: need 0 <= start_pos_m < end_pos_m, got "
                             f"{self.start_pos_m}, {self.end_pos_m}")
        if self.route_index < 0:
            raise InputError(f"stop {self.stop_id!r}: route_index must be >= 0, got {self.route_index}")


@dataclass(frozen=True)
class BusLine:
    """A bus line: one full round trip from its terminal back to it.

    Attributes
    ----------
    line_id, name, description : str
        Identification; the description names the streets.
    edges : tuple of str
        Edge ids of the round trip in driving order (edges may repeat).
    stops : tuple of BusStop
        Calls in order; the first and last are the terminal.
    terminal_stop_id, charger_stop_id : str
        Where buses lay over, and where a charger is assumed.
    dwell_s : float
        Dwell time at each intermediate stop, s.
    """

    line_id: str
    name: str
    description: str
    edges: tuple[str, ...]
    stops: tuple[BusStop, ...]
    terminal_stop_id: str
    charger_stop_id: str
    dwell_s: float

    def __post_init__(self) -> None:
        if len(self.edges) < 2:
            raise InputError(f"line {self.line_id!r}: edges must list at least two edges")
        if len(self.stops) < 2:
            raise InputError(f"line {self.line_id!r}: stops must list at least two calls")
        if self.stops[0].stop_id != self.terminal_stop_id or self.stops[-1].stop_id != self.terminal_stop_id:
            raise InputError(f"line {self.line_id!r}: stops must start and end at the terminal")
        for s in self.stops:
            if s.route_index >= len(self.edges) or self.edges[s.route_index] != s.edge_id:
                raise InputError(f"line {self.line_id!r}: stop {s.stop_id!r} route_index does not match its edge")
        order = [(s.route_index, s.end_pos_m) for s in self.stops]
        if order != sorted(order) or len(set(order)) != len(order):
            raise InputError(f"line {self.line_id!r}: stops are not in driving order")

    @property
    def depart_pos_m(self) -> float:
        """Lane position on ``edges[0]`` where a round trip starts, m."""
        return self.stops[0].end_pos_m

    @property
    def arrival_pos_m(self) -> float:
        """Lane position on ``edges[-1]`` where a round trip ends, m."""
        return self.stops[-1].end_pos_m

    def to_json(self) -> dict[str, Any]:
        """Plain-data form (written to ``lines.json``)."""
        return {
            "line_id": self.line_id, "name": self.name, "description": self.description,
            "edges": list(self.edges), "stops": [s.__dict__ for s in self.stops],
            "terminal_stop_id": self.terminal_stop_id, "charger_stop_id": self.charger_stop_id,
            "dwell_s": self.dwell_s,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "BusLine":
        """Inverse of :meth:`to_json`."""
        stops = tuple(BusStop(**s) for s in d["stops"])
        return cls(d["line_id"], d["name"], d["description"], tuple(d["edges"]), stops,
                   d["terminal_stop_id"], d["charger_stop_id"], float(d["dwell_s"]))


def load_lines(built: "BuiltNetwork") -> tuple[BusLine, ...]:
    """The lines of a built network, read from its ``lines.json``.

    Raises
    ------
    InputError
        Missing or malformed file.
    """
    path = built.lines_file
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
        return tuple(BusLine.from_json(d) for d in raw)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{path}: cannot read lines: {exc}") from None


@functools.lru_cache(maxsize=4)
def _read_net(net_file: str):
    import sumolib  # offline net reading

    return sumolib.net.readNet(net_file, withInternal=True)


def _bus_lanes(edge):
    return [ln for ln in edge.getLanes() if ln.allows(_VCLASS)]


def _choose_lanes(net, edges: tuple[str, ...]):
    """Lane per edge: rightmost bus lane that continues to the next chosen lane.

    Chosen backwards so each lane, where possible, connects straight into the
    lane chosen for the next edge (no lateral jump in the polyline).
    """
    objs = [net.getEdge(e) for e in edges]
    lanes = [None] * len(objs)
    lanes[-1] = _bus_lanes(objs[-1])[0]
    for i in range(len(objs) - 2, -1, -1):
        cands = [ln for ln in _bus_lanes(objs[i]) if any(c.getTo() is objs[i + 1] for c in ln.getOutgoing())]
        if not cands:
            raise InputError(f"no bus lane of edge {edges[i]!r} connects to edge {edges[i + 1]!r}")
        straight = [ln for ln in cands if any(c.getToLane() is lanes[i + 1] for c in ln.getOutgoing())]
        lanes[i] = (straight or cands)[0]
    return objs, lanes


def _connection(lane, to_edge, to_lane):
    conns = [c for c in lane.getOutgoing() if c.getTo() is to_edge]
    exact = [c for c in conns if c.getToLane() is to_lane]
    return (exact or sorted(conns, key=lambda c: c.getToLane().getIndex()))[0]


def _shape_length(shape) -> float:
    a = np.asarray(shape, dtype=float)
    return float(np.hypot(*np.diff(a[:, :2], axis=0).T).sum())


@dataclass(frozen=True)
class LinePolyline:
    """Raw polyline of one round trip (arrays per vertex, net coordinates).

    Attributes
    ----------
    x_m, y_m : ndarray
        Vertices, m (SUMO x/y).
    speed_limit_mps : ndarray
        Limit of the segment starting at each vertex, m/s.
    distance_m : ndarray
        Cumulative distance of each vertex from the departure point, m.
    stop_distance_m : ndarray
        Distances of the stops after departure (last = route end), m.
    stop_ids : tuple of str
        Ids of those stops.
    edge_start_m : ndarray
        Distance at which each route edge's lane starts (the first is <= 0), m.
    edge_scale : ndarray
        Polyline metres per SUMO lane-position metre of each route edge's lane.
    z_m : ndarray or None
        Elevation of each vertex, m (SUMO z); None when the net has no elevation (all z 0).
    """

    x_m: np.ndarray
    y_m: np.ndarray
    speed_limit_mps: np.ndarray
    distance_m: np.ndarray
    stop_distance_m: np.ndarray
    stop_ids: tuple[str, ...]
    edge_start_m: np.ndarray
    edge_scale: np.ndarray
    z_m: np.ndarray | None = None

    @property
    def length_m(self) -> float:
        """Length of the round trip, m."""
        return float(self.distance_m[-1])


def line_polyline(built: "BuiltNetwork", line_id: str) -> LinePolyline:
    """Polyline of a line's round trip along the lanes a bus drives.

    Parameters
    ----------
    built : BuiltNetwork
        From :func:`sumo_nets.build.build_network`.
    line_id : str
        A line of ``built``.

    Returns
    -------
    LinePolyline
    """
    line = built.line(line_id)
    return path_polyline(built, line.edges, line.stops)


def path_polyline(built: "BuiltNetwork", edges: tuple[str, ...], stops: tuple[BusStop, ...]) -> LinePolyline:
    """Polyline along ``edges`` from the first of ``stops`` (the departure point) to the last.

    Parameters
    ----------
    built : BuiltNetwork
    edges : tuple of str
        Edge ids in driving order (a line's round trip, or a deadhead's path).
    stops : tuple of BusStop
        At least two, in driving order, each ``route_index`` into ``edges``; the bus departs at
        the first one's ``end_pos_m`` and the route ends at the last one's.

    Returns
    -------
    LinePolyline
    """
    net = _read_net(str(built.net_file))
    objs, lanes = _choose_lanes(net, tuple(edges))
    xs, ys, zs, vs, starts, scales = [], [], [], [], [], []
    n_pts = 0
    for i, lane in enumerate(lanes):
        shape = np.asarray(lane.getShape3D(), dtype=float)
        starts.append(n_pts)
        scales.append(_shape_length(shape) / lane.getLength())
        pieces = [shape]
        if i + 1 < len(lanes):
            conn = _connection(lane, objs[i + 1], lanes[i + 1])
            via = conn.getViaLaneID()
            while via:  # a junction may chain several internal lanes
                vlane = net.getLane(via)
                pieces.append(np.asarray(vlane.getShape3D(), dtype=float))
                outs = vlane.getOutgoing()
                via = outs[0].getViaLaneID() if outs else ""
        for p in pieces:
            xs.append(p[:, 0])
            ys.append(p[:, 1])
            zs.append(p[:, 2])
            vs.append(np.full(len(p), lane.getSpeed()))
            n_pts += len(p)
    x, y, z, v = np.concatenate(xs), np.concatenate(ys), np.concatenate(zs), np.concatenate(vs)
    seg = np.hypot(np.diff(x), np.diff(y))
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    edge_start = cum[np.asarray(starts)]
    edge_scale = np.asarray(scales)
    keep = np.concatenate([[True], seg > _MIN_SEGMENT_M])
    x, y, z, v, cum = x[keep], y[keep], z[keep], v[keep], cum[keep]

    def dist(stop: BusStop) -> float:
        return float(edge_start[stop.route_index] + stop.end_pos_m * edge_scale[stop.route_index])

    d0, d1 = dist(stops[0]), dist(stops[-1])
    inner = (cum > d0 + _MIN_SEGMENT_M) & (cum < d1 - _MIN_SEGMENT_M)
    ends = np.array([d0, d1])
    seg_idx = np.clip(np.searchsorted(cum, ends, side="right") - 1, 0, len(cum) - 2)
    ex, ey, ez = np.interp(ends, cum, x), np.interp(ends, cum, y), np.interp(ends, cum, z)
    x = np.concatenate([[ex[0]], x[inner], [ex[1]]])
    y = np.concatenate([[ey[0]], y[inner], [ey[1]]])
    z = np.concatenate([[ez[0]], z[inner], [ez[1]]])
    v = np.concatenate([[v[seg_idx[0]]], v[inner], [v[seg_idx[1]]]])
    d = np.concatenate([[d0], cum[inner], [d1]]) - d0
    stop_d = np.array([dist(s) for s in stops[1:]]) - d0
    return LinePolyline(x, y, v, d, stop_d, tuple(s.stop_id for s in stops[1:]), edge_start - d0, edge_scale,
                        z if np.any(z != 0.0) else None)


@dataclass(frozen=True)
class EdgeOffsets:
    """Map SUMO (route index, lane position) to distance along a line's route.

    Attributes
    ----------
    edge_ids : tuple of str
        The route's edges in order (may repeat; index them by route index).
    start_m : ndarray
        Distance along the route where each edge's lane starts, m (first <= 0).
    scale : ndarray
        Route metres per lane-position metre on each edge (about 1).
    """

    edge_ids: tuple[str, ...]
    start_m: np.ndarray
    scale: np.ndarray

    def distance_m(self, route_index, lane_pos_m):
        """Distance along the route, m, of lane position(s) on route edge(s) (vectorised)."""
        i = np.asarray(route_index)
        return self.start_m[i] + np.asarray(lane_pos_m, dtype=float) * self.scale[i]


def edge_offsets(built: "BuiltNetwork", line_id: str) -> EdgeOffsets:
    """Start distance along the route of every edge of a line's round trip."""
    poly = line_polyline(built, line_id)
    return EdgeOffsets(built.line(line_id).edges, poly.edge_start_m, poly.edge_scale)


def line_route(built: "BuiltNetwork", line_id: str, *, spacing_m: float = 6.8):
    """The ECP route of a line's round trip.

    Parameters
    ----------
    built : BuiltNetwork
    line_id : str
    spacing_m : float
        Resampling step of the route, m (the paper's 6.8 m by default).

    Returns
    -------
    ecp.Route
        Lon/lat from the net's projection (``projParameter`` and ``netOffset``); grade from the
        lanes' z where the net has elevation (netconvert ``--osm.elevation``), else None.
    """
    poly = line_polyline(built, line_id)
    ox, oy = built.net_offset_m
    projection = Projection(built.proj_parameter, offset_x_m=ox, offset_y_m=oy)
    return Route.from_polyline(poly.x_m, poly.y_m, poly.speed_limit_mps, poly.stop_distance_m,
                               spacing_m=spacing_m, z_m=poly.z_m, projection=projection,
                               name=f"{built.name}:{line_id}")
