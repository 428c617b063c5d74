"""From routed patterns to bus stops, round-trip lines and the starter scenario's lines.

One job: name the ``<busStop>`` of every placed stop (one per GTFS stop and lane), build one
round trip per route from its busiest pattern of each direction, pick the terminal most lines
pass, and collect each scenario line's departures at its terminal from the timetable. With
``terminals="shared"`` the scenario takes only the lines through that terminal; with ``"any"``
the busiest lines wherever they turn (a line through the shared terminal still starts there;
the others keep their own), and the shared terminal is the depot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ecp.errors import InputError
from sumo_nets.lines import BusLine
from sumo_nets.patterns import Pattern, sumo_id
from sumo_nets.roundtrip import bus_core, close_round_trip, pick_terminal, rotate, trim_piece, with_call

__all__ = ["LinePlan", "TERMINAL_CHOICES", "plan_lines"]

#: ``--terminals``: the scenario's lines share one terminal, or may turn at any.
TERMINAL_CHOICES = ("shared", "any")

_DWELL_S = 10.0


@dataclass
class LinePlan:
    """Stops, lines and the scenario's choice.

    Attributes
    ----------
    busstops : busStop id -> dict(id, name, gtfs_stop_id, edge, lane, start_pos_m, end_pos_m, lines).
    lines : line id -> round trip (the scenario's lines restarted at ``terminal``).
    routes : one dict per route with at least one built pattern: line_id, route_id,
        route_short_name, patterns, connections_m, status ('' = built) and in_scenario.
    terminal : the busStop most lines pass ('' when no line was built): the scenario's shared
        terminal, and its depot.
    scenario_lines : line ids of the starter scenario, busiest first.
    terminal_of : scenario line id -> its terminal busStop (``terminal`` unless ``terminals="any"``).
    departures_s : line id -> sorted times the line's trips leave its terminal (s after midnight).
    cycle_s : line id -> scheduled round-trip time: the GTFS times of its patterns plus its
        connections at :data:`CONNECTION_SPEED_MPS`, s.
    """

    busstops: dict[str, dict] = field(default_factory=dict)
    lines: dict[str, BusLine] = field(default_factory=dict)
    routes: list[dict] = field(default_factory=list)
    terminal: str = ""
    scenario_lines: list[str] = field(default_factory=list)
    terminal_of: dict[str, str] = field(default_factory=dict)
    departures_s: dict[str, np.ndarray] = field(default_factory=dict)
    cycle_s: dict[str, float] = field(default_factory=dict)


#: Speed assumed on a stop-less connection between two directions, m/s (about 18 km/h).
CONNECTION_SPEED_MPS = 5.0


def _name_stops(pats: list[Pattern], names: pd.Series) -> dict[str, dict]:
    lanes: dict[str, set[str]] = {}
    for p in pats:
        for sid, ms in zip(p.stop_ids, p.matched.stops):
            lanes.setdefault(sid, set()).add(ms.lane)
    ids = {}
    for sid, ls in lanes.items():
        for i, lane in enumerate(sorted(ls)):
            ids[(sid, lane)] = sumo_id(f"gtfs{sid}" if len(ls) == 1 else f"gtfs{sid}_{i}")
    stops: dict[str, dict] = {}
    for p in pats:
        bs = []
        for sid, ms in zip(p.stop_ids, p.matched.stops):
            b = ids[(sid, ms.lane)]
            bs.append(b)
            d = stops.setdefault(b, {"id": b, "name": str(names.get(sid, "")), "gtfs_stop_id": sid, "edge": ms.edge,
                                     "lane": ms.lane, "start_pos_m": ms.start_pos_m, "end_pos_m": ms.end_pos_m,
                                     "lines": set()})
            d["lines"].add(p.route_short_name or p.route_id)
        p.busstop_ids = tuple(bs)
    return stops


def _piece(p: Pattern, busstops: dict[str, dict]):
    return list(p.matched.edges), [busstops[b] for b in p.busstop_ids]


def _sched_s(p: Pattern, seq: pd.DataFrame) -> float:
    """Median scheduled time of the pattern's trips from its first to its last served stop, s."""
    arr, dep = seq["arrival_time_s"].to_numpy(), seq["departure_time_s"].to_numpy()
    t = np.array([arr[r + p.offset + len(p.stop_ids) - 1] - dep[r + p.offset] for r in p.first_rows])
    t = t[np.isfinite(t)]  # GTFS allows untimed stops: an untimed end stop says nothing
    return float(np.median(t)) if len(t) else p.built_length_m / CONNECTION_SPEED_MPS


def _round_trip(net, lid: str, rid: str, short: str, pieces, used: list[Pattern]):
    """Both directions as one round trip; where they cannot be joined, the first direction alone
    that closes (back to its first stop without stops). Returns (line, connections, patterns used)."""
    options = [(pieces, used)] + ([([pc], [p]) for pc, p in zip(pieces, used)] if len(pieces) > 1 else [])
    first_error = None
    for pcs, pats in options:
        try:
            line, conns = close_round_trip(
                net, lid, short or rid,
                f"GTFS route {rid} ({short}): patterns {', '.join(p.pattern_id for p in pats)} as one round trip",
                pcs, _DWELL_S)
            return line, conns, pats
        except InputError as exc:
            first_error = first_error or exc
    raise first_error


def _line_ids(routes: list[tuple[str, str]]) -> dict[str, str]:
    short = [s for _, s in routes]
    return {rid: sumo_id(s) if s and short.count(s) == 1 else sumo_id(rid) for rid, s in routes}


def plan_lines(net, pats: list[Pattern], day_trips: pd.DataFrame, seq: pd.DataFrame,
               max_lines: int, terminals: str = "shared") -> LinePlan:
    """See the module docstring; ``pats`` are the built patterns (``matched`` set).

    Raises
    ------
    InputError
        No route gave a round trip (one line naming the first route's reason).
    """
    seq = seq.reset_index(drop=True)
    names = seq.drop_duplicates("stop_id").set_index("stop_id")["stop_name"]
    plan = LinePlan(busstops=_name_stops(pats, names))
    by_route: dict[str, list[Pattern]] = {}
    for p in pats:
        by_route.setdefault(p.route_id, []).append(p)
    ids = _line_ids([(r, ps[0].route_short_name) for r, ps in sorted(by_route.items())])
    trips_of = {r: sum(len(p.trip_ids) for p in ps) for r, ps in by_route.items()}
    core = bus_core(net)
    for rid, ps in sorted(by_route.items()):
        mains = {}
        for p in ps:  # busiest pattern per direction (ties: more stops, then id)
            best = mains.get(p.direction_id)
            if best is None or (len(p.trip_ids), len(p.stop_ids), best.pattern_id) > \
                    (len(best.trip_ids), len(best.stop_ids), p.pattern_id):
                mains[p.direction_id] = p
        used = [mains[d] for d in sorted(mains)]
        lid = ids[rid]
        row = {"line_id": lid, "route_id": rid, "route_short_name": ps[0].route_short_name,
               "patterns": [p.pattern_id for p in used], "connections_m": [], "status": "",
               "in_scenario": False, "trips_day": trips_of[rid], "trimmed_stops": []}
        pieces, kept = [], []
        for p in used:
            e, s, cut = trim_piece(*_piece(p, plan.busstops), core)
            row["trimmed_stops"] += [c["id"] for c in cut]
            if s:
                pieces.append((e, s))
                kept.append(p)
        used = kept
        try:
            if not pieces:
                raise InputError("no stop lies where a bus can turn back inside the extract")
            line, conns, used = _round_trip(net, lid, rid, ps[0].route_short_name, pieces, used)
        except InputError as exc:
            row["status"] = f"no round trip: {exc}"
            plan.routes.append(row)
            continue
        row["patterns"] = [p.pattern_id for p in used]
        row["connections_m"] = conns
        plan.lines[lid] = line
        plan.cycle_s[lid] = sum(_sched_s(p, seq) for p in used) + sum(conns) / CONNECTION_SPEED_MPS
        plan.routes.append(row)
    if not plan.lines:
        first = plan.routes[0]
        raise InputError(f"nothing usable: no route gave a round trip (route {first['route_id']}: {first['status']})")
    _choose(plan, by_route, ids, trips_of, seq, max_lines, terminals)
    return plan


def _timed_at(arr: np.ndarray, first_row: int, k: int) -> float:
    """Arrival at call ``k`` of a trip whose run starts at ``first_row``; an untimed stop takes the
    last timed one before it in the run (NaN if none)."""
    for j in range(k, -1, -1):
        if np.isfinite(arr[first_row + j]):
            return float(arr[first_row + j])
    return float("nan")


def _choose(plan: LinePlan, by_route, ids, trips_of, seq, max_lines: int, terminals: str) -> None:
    """Terminal, the scenario's lines (busiest first, at most ``max_lines``), their departures."""
    if terminals not in TERMINAL_CHOICES:
        raise InputError(f"--terminals: must be one of {', '.join(TERMINAL_CHOICES)}, got {terminals!r}")
    weight = {ids[r]: float(n) for r, n in trips_of.items()}
    plan.terminal = pick_terminal(plan.lines, weight, plan.busstops)
    term = plan.busstops[plan.terminal]
    for lid, ln in list(plan.lines.items()):  # a line driving past the terminal calls there
        if term["edge"] in ln.edges:
            plan.lines[lid] = with_call(ln, term)
    through = {lid for lid, ln in plan.lines.items() if any(s.stop_id == plan.terminal for s in ln.stops)}
    candidates = through if terminals == "shared" else set(plan.lines)
    plan.scenario_lines = sorted(candidates, key=lambda lid: (-weight[lid], lid))[:max_lines]
    arr = seq["arrival_time_s"].to_numpy()
    route_of = {v: k for k, v in ids.items()}
    for lid in plan.scenario_lines:
        if lid in through:
            plan.lines[lid] = rotate(plan.lines[lid], plan.terminal)
        t_id = plan.lines[lid].terminal_stop_id
        plan.terminal_of[lid] = t_id
        times = []
        for p in by_route[route_of[lid]]:
            t_edge = plan.busstops[t_id]["edge"]
            if t_id in p.busstop_ids:
                k = p.busstop_ids.index(t_id)
            elif t_edge in p.matched.edges:  # drives past: the time at the stop before
                j = p.matched.edges.index(t_edge)
                k = max([i for i, b in enumerate(p.busstop_ids)
                         if plan.busstops[b]["edge"] in p.matched.edges[:j + 1]] or [0])
            else:
                continue
            times += [_timed_at(arr, r, p.offset + k) for r in p.first_rows]
        t = np.asarray(times, dtype=float)
        plan.departures_s[lid] = np.sort(t[np.isfinite(t)])
    for row in plan.routes:
        lid = row["line_id"]
        if lid in plan.scenario_lines:
            row["in_scenario"] = True
        elif not row["status"]:
            row["status"] = ("not in the starter scenario: " +
                             (f"does not pass the shared terminal {plan.terminal} (--terminals any takes "
                              f"lines with terminals of their own)" if lid not in candidates else
                              f"only the {max_lines} busiest lines are taken (--max-lines)"))
