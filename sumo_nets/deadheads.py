"""Deadhead paths: how an empty bus drives between two places of a built network.

One job: for an ordered pair of places (bus stops of the network's lines: terminals, the
depot, charger locations) the bus path between them (:func:`sumo_nets.paths.bus_path`), the
SUMO route that drives it, and its ECP route (:func:`sumo_nets.lines.path_polyline`), from
which the planners get the leg's time and energy (:mod:`scenarios.cosim.facts`). A deadhead
departs at the first stop's ``end_pos_m`` and arrives at the second's, as a line's round trip
does at its terminal. Offline (sumolib), no SUMO run.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable
from xml.sax.saxutils import quoteattr

from ecp import Projection, Route
from ecp.errors import InputError

from .lines import BusStop, _read_net, path_polyline
from .paths import bus_path

if TYPE_CHECKING:  # pragma: no cover
    from .build import BuiltNetwork

__all__ = ["DeadheadPath", "deadhead_path", "deadhead_paths", "deadhead_route", "deadhead_routes_xml",
           "place_stops"]


@dataclass(frozen=True)
class DeadheadPath:
    """An empty bus's drive from place ``src`` to place ``dest`` (bus stop ids).

    Attributes
    ----------
    src, dest : str
        Bus stop ids, different.
    edges : tuple of str
        Edge ids in driving order, from the edge of ``src`` to the edge of ``dest``.
    depart_pos_m, arrival_pos_m : float
        Lane positions on the first and last edge where the bus departs and arrives [m].
    """

    src: str
    dest: str
    edges: tuple[str, ...]
    depart_pos_m: float
    arrival_pos_m: float

    def __post_init__(self) -> None:
        if self.src == self.dest:
            raise InputError(f"deadhead {self.src!r} -> {self.dest!r}: a deadhead joins two different places")
        if not self.edges:
            raise InputError(f"deadhead {self.src!r} -> {self.dest!r}: no edges")

    @property
    def route_id(self) -> str:
        """The SUMO route id of this leg (in the file of :func:`deadhead_routes_xml`)."""
        return f"deadhead_{self.src}__{self.dest}"


def place_stops(built: "BuiltNetwork") -> dict[str, BusStop]:
    """Every bus stop a line of ``built`` calls at, by id (the places a depot or charger can be)."""
    out: dict[str, BusStop] = {}
    for ln in built.lines:
        for s in ln.stops:
            out.setdefault(s.stop_id, s)
    return out


def _stop(built: "BuiltNetwork", stops: dict[str, BusStop], place: str) -> BusStop:
    if place not in stops:
        raise InputError(f"place {place!r}: not a bus stop of network {built.name!r}")
    return stops[place]


def deadhead_path(built: "BuiltNetwork", src: str, dest: str) -> DeadheadPath:
    """The bus path from stop ``src`` to stop ``dest`` (least travel time, as the lines' own)."""
    return _cached_path(built, src, dest)


@functools.lru_cache(maxsize=1024)
def _cached_path(built: "BuiltNetwork", src: str, dest: str) -> DeadheadPath:
    stops = place_stops(built)
    a, b = _stop(built, stops, src), _stop(built, stops, dest)
    if a.edge_id == b.edge_id and b.end_pos_m > a.end_pos_m:
        edges: tuple[str, ...] = (a.edge_id,)
    else:
        edges = tuple(bus_path(_read_net(str(built.net_file)), a.edge_id, b.edge_id))
    return DeadheadPath(src, dest, edges, a.end_pos_m, b.end_pos_m)


def deadhead_paths(built: "BuiltNetwork", places: Iterable[str]) -> tuple[DeadheadPath, ...]:
    """The paths between every ordered pair of different ``places``, sorted by (src, dest)."""
    ps = sorted(set(places))
    return tuple(deadhead_path(built, a, b) for a in ps for b in ps if a != b)


def deadhead_route(built: "BuiltNetwork", path: DeadheadPath, *, spacing_m: float = 6.8) -> Route:
    """The ECP route of a deadhead: one stop, at its end (an empty bus calls nowhere)."""
    stops = place_stops(built)
    a, b = stops[path.src], stops[path.dest]
    first = BusStop(a.stop_id, a.name, a.edge_id, a.lane_id, a.start_pos_m, a.end_pos_m, 0)
    last = BusStop(b.stop_id, b.name, b.edge_id, b.lane_id, b.start_pos_m, b.end_pos_m, len(path.edges) - 1)
    poly = path_polyline(built, path.edges, (first, last))
    ox, oy = built.net_offset_m
    projection = Projection(built.proj_parameter, offset_x_m=ox, offset_y_m=oy)
    return Route.from_polyline(poly.x_m, poly.y_m, poly.speed_limit_mps, poly.stop_distance_m,
                               spacing_m=spacing_m, z_m=poly.z_m, projection=projection,
                               name=f"{built.name}:{path.route_id}")


def deadhead_routes_xml(paths: Iterable[DeadheadPath]) -> str:
    """A SUMO route file with one ``<route>`` per deadhead path (no stops)."""
    rows = ['<?xml version="1.0" encoding="UTF-8"?>',
            "<!-- deadhead legs between the scenario's places; a bus departs at the first stop's endPos -->",
            "<routes>"]
    rows += [f"    <route id={quoteattr(p.route_id)} edges={quoteattr(' '.join(p.edges))}/>" for p in paths]
    rows.append("</routes>")
    return "\n".join(rows) + "\n"
