"""A scenario on a built network -> the scheduler's problem data (:class:`scheduler.model.Instance`).

One job: join what the scenario file says (headways, fleet, chargers, tariff) with what the
network and the co-simulation know (line terminals and stops; each line's distance, running
time and the ECP's empty-road trip energy, :class:`LineFacts`). Every line is a round trip
from its terminal back to it, so a departure is one trip with origin = destination = terminal.
The places of the day are the lines' terminals, the depot and the chargers' locations, each a
bus stop of the network (:func:`instance_places`); where there is more than one, the deadhead
legs between them (:func:`scenarios.cosim.facts.deadhead_legs`, driven in SUMO by the
co-simulation) are part of the instance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from ecp.errors import InputError
from scenarios.config import Scenario
from scenarios.wiring import Wiring, wire
from scheduler.model import DeadheadLeg, DeadheadMatrix, Fleet, Instance, Timetable
from scheduler.timetable import LineSpec, timetable_from_headways
from sumo_nets.build import BuiltNetwork

__all__ = ["LineFacts", "build_instance", "instance_places"]


@dataclass(frozen=True)
class LineFacts:
    """What the co-simulation measured for one line's round trip on an empty road.

    Attributes
    ----------
    distance_m : driven length of the round trip [m], > 0.
    running_time_s : predicted terminal-to-terminal time [s], > 0.
    planned_energy_j : the ECP's empty-road trip energy [J], >= 0 (no safety margin).
    """

    distance_m: float
    running_time_s: float
    planned_energy_j: float

    def __post_init__(self) -> None:
        for name, low_open in (("distance_m", True), ("running_time_s", True), ("planned_energy_j", False)):
            v = getattr(self, name)
            ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or (v <= 0 if low_open else v < 0):
                raise InputError(f"LineFacts.{name}: must be a finite number {'>' if low_open else '>='} 0, got {v!r}")


def instance_places(scenario: Scenario | Wiring, built: BuiltNetwork) -> tuple[str, ...]:
    """The places of the day, sorted: the scenario lines' terminals, the depot and the chargers.

    The depot defaults to the terminal when the lines share one; a place must be a bus stop of
    one of the network's lines (InputError naming the scenario key otherwise).
    """
    w = scenario if isinstance(scenario, Wiring) else wire(scenario)
    src = w.source
    by_id = {ln.line_id: ln for ln in built.lines}
    stops = {s.stop_id for ln in built.lines for s in ln.stops}
    terminals = sorted({by_id[lc.line_id].terminal_stop_id for lc in w.timetable.lines if lc.line_id in by_id})
    depot = _depot(w, terminals)
    _check_place(src, "[fleet] depot", depot, stops, terminals, built.name)
    for i, c in enumerate(w.chargers):
        _check_place(src, f"[chargers[{i}]] location", c.location, stops, terminals, built.name)
    return tuple(sorted(set(terminals) | {depot} | {c.location for c in w.chargers}))


def _depot(w: Wiring, terminals: list[str]) -> str:
    if w.fleet.depot is not None:
        return w.fleet.depot
    if len(terminals) > 1:
        raise InputError(f"{w.source}: [fleet] depot: the lines have several terminals ({', '.join(terminals)}); "
                         f"name the depot")
    return terminals[0]


def build_instance(scenario: Scenario | Wiring, built: BuiltNetwork, line_facts: Mapping[str, LineFacts],
                   deadhead_legs: Mapping[tuple[str, str], DeadheadLeg] | None = None) -> Instance:
    """The service day of ``scenario`` on ``built``.

    Parameters
    ----------
    scenario : Scenario or Wiring
        From :func:`scenarios.config.load_scenario` (wired here with :func:`scenarios.wiring.wire`).
    built : BuiltNetwork
        The network named by ``[scenario] network``.
    line_facts : mapping line id -> LineFacts
        For every line of the scenario. A line's ``running_time_min`` in the file overrides
        the measured running time in the timetable; distance and energy always come from here.
    deadhead_legs : mapping (from, to) -> DeadheadLeg, optional
        Every ordered pair of different :func:`instance_places` (from
        :func:`scenarios.cosim.facts.deadhead_legs`); needed only where there are several places.

    Only departures inside the service window ``[service_start, service_end)`` are kept.

    Raises
    ------
    InputError
        A line, depot or charger location unknown to the network, facts missing for a line,
        or a deadhead leg missing (one line naming the scenario key).
    """
    w = scenario if isinstance(scenario, Wiring) else wire(scenario)
    src = w.source
    if built.name != w.network and Path(w.network).name != built.name:
        raise InputError(f"{src}: [scenario] network: is {w.network!r} but the built network is "
                         f"{built.name!r}")
    by_id = {ln.line_id: ln for ln in built.lines}
    specs, terminals = [], []
    for i, lc in enumerate(w.timetable.lines):
        if lc.line_id not in by_id:
            raise InputError(f"{src}: [lines[{i}]] id: line {lc.line_id!r} is not in network {built.name!r} "
                             f"(known: {', '.join(by_id)})")
        if lc.line_id not in line_facts:
            raise InputError(f"line_facts: no facts for line {lc.line_id!r} of {src}")
        facts, term = line_facts[lc.line_id], by_id[lc.line_id].terminal_stop_id
        running = lc.running_time_s if lc.running_time_s is not None else facts.running_time_s
        specs.append(LineSpec(lc.line_id, term, term, lc.bands, running, facts.distance_m, facts.planned_energy_j))
        terminals.append(term)
    # timetable_from_headways writes both directions of a line; a loop's direction 1 would
    # duplicate every departure, so only direction 0 is kept.
    trips = tuple(t for t in timetable_from_headways(specs).trips
                  if t.direction == 0 and w.timetable.keeps(t.departure_s))
    if not trips:
        raise InputError(f"{src}: [scenario] service_start/service_end: no departure of the lines' "
                         f"headway bands lies in the service window")
    timetable = Timetable(trips)

    places = instance_places(w, built)
    fleet = Fleet(w.fleet.buses, w.fleet.spares, _depot(w, sorted(set(terminals))), w.fleet.battery)
    try:
        deadheads = _deadheads(places, deadhead_legs)
        return Instance(timetable, fleet, w.chargers, deadheads, w.tariff, w.fleet.min_turnaround_s)
    except InputError as exc:
        raise InputError(f"{src}: {exc}") from None


def _deadheads(places: tuple[str, ...], legs: Mapping[tuple[str, str], DeadheadLeg] | None) -> DeadheadMatrix:
    if len(places) == 1:
        zero = np.zeros((1, 1))
        return DeadheadMatrix(places, zero, zero, zero)
    if legs is None:
        raise InputError(f"places {', '.join(places)}: deadhead legs between them are needed "
                         f"(scenarios.cosim.facts.deadhead_legs)")
    return DeadheadMatrix.from_legs({(a, b): legs[(a, b)] for a in places for b in places
                                     if a != b and (a, b) in legs}, symmetric=False)


def _check_place(src: str, key: str, place: str, stops: set[str], terminals: list[str], network: str) -> None:
    if place not in stops:
        raise InputError(f"{src}: {key}: unknown stop {place!r} in network {network!r} "
                         f"(a bus stop of one of its lines; terminals: {', '.join(terminals)})")
