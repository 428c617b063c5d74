"""Traffic signals along a bus line, from the signal programs in its SUMO net.

One job: an operator knows the timing plans of the traffic lights on its lines. For every
signal-controlled connection a line's round trip takes (route edge i to edge i+1, controlled by
a ``<tlLogic>``), :func:`line_signals` gives where its stop line is along the route and what
its program means for a bus arriving there: cycle, green and red time, the probability of
having to stop and the mean wait. :func:`signal_places` turns that into the
``(route point index, stop probability, mean wait [s])`` triple of
:meth:`ecp.history.LineHistory.places`, so it can serve as a prior for the traffic-aware
prediction before (or besides) any recorded trip.

Model of one signal, for a bus arriving at a time uniform over the cycle (no coordination with
the previous signal, no queue, no actuation):

* green = the phases whose state at the connection's link index is ``G`` (priority) or ``g``
  (permissive: a bus turning left across oncoming traffic may still have to yield); every other
  state, yellow ``y`` and red-yellow ``u`` included, is red for a bus (it stops for yellow: a
  12 m bus rarely clears the junction in a 3 s amber from cruising speed);
* P(stop) = red / cycle; mean wait given a stop = red / 2; expected wait per passage =
  red^2 / (2 cycle).

Actuated programs (``type="actuated"``) stretch their phases between ``minDur`` and ``maxDur``
on detector calls; the programmed ``duration`` is taken as nominal and the type is recorded.

Offline only (sumolib); the stop line is the end of the incoming lane, in the route-distance
coordinate of :func:`sumo_nets.lines.line_route` (distance from the departure point, m).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ecp.errors import InputError
from sumo_nets.lines import _choose_lanes, _connection, line_polyline

if TYPE_CHECKING:
    from ecp import Route
    from sumo_nets.build import BuiltNetwork

__all__ = ["GREEN_STATES", "LineSignals", "line_signals", "signal_places"]

#: Signal states in which a bus may pass: priority green and permissive green.
GREEN_STATES = frozenset("Gg")
# A stop line may lie this far past the route end (float rounding of lane lengths), m.
_TOL_M = 1e-6


@dataclass(frozen=True)
class LineSignals:
    """The signals a line's round trip passes, in driving order (one entry per passage).

    Attributes
    ----------
    line_id : str
        The line.
    route_length_m : float
        Length of the round trip, m (that of :func:`sumo_nets.lines.line_polyline`).
    distance_m : ndarray
        Route distance of each stop line (end of the incoming lane) from the departure, m.
    route_index : ndarray of int
        Index of the incoming edge in the line's edge list.
    tls_id, program_id, program_type : tuple of str
        The ``<tlLogic>`` id, its ``programID`` and ``type`` (``static``, ``actuated``, ...).
    link_index : ndarray of int
        The connection's index into the program's state strings.
    cycle_s : ndarray
        Sum of the program's phase durations, s.
    green_s, red_s : ndarray
        Time per cycle the connection is green (``G``/``g``) and not green, s.
    stop_probability : ndarray
        red / cycle: P(stop) for a bus arriving at a uniform random time.
    mean_wait_s : ndarray
        red / 2: mean wait of a bus that has to stop, s.
    expected_wait_s : ndarray
        red^2 / (2 cycle): mean wait per passage (stop or not), s.
    """

    line_id: str
    route_length_m: float
    distance_m: np.ndarray
    route_index: np.ndarray
    tls_id: tuple[str, ...]
    program_id: tuple[str, ...]
    program_type: tuple[str, ...]
    link_index: np.ndarray
    cycle_s: np.ndarray
    green_s: np.ndarray
    red_s: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.tls_id)
        for name in ("distance_m", "route_index", "link_index", "cycle_s", "green_s", "red_s"):
            arr = np.asarray(getattr(self, name), dtype=np.intp if name.endswith("index") else float)
            if arr.shape != (n,):
                raise InputError(f"LineSignals {self.line_id!r}: {name} has shape {arr.shape}, expected ({n},)")
            if not np.all(np.isfinite(arr)):
                raise InputError(f"LineSignals {self.line_id!r}: {name} contains NaN or infinite values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if len(self.program_id) != n or len(self.program_type) != n:
            raise InputError(f"LineSignals {self.line_id!r}: program_id/program_type must have {n} entries")
        d = self.distance_m
        if n and (d[0] < 0 or d[-1] > self.route_length_m + _TOL_M):
            raise InputError(f"LineSignals {self.line_id!r}: distance_m must lie within 0..{self.route_length_m:.1f} m")
        if np.any(np.diff(d) <= 0):
            raise InputError(f"LineSignals {self.line_id!r}: distance_m is not strictly increasing")
        if np.any(self.cycle_s <= 0):
            raise InputError(f"LineSignals {self.line_id!r}: cycle_s must be > 0")
        if np.any(self.green_s < 0) or np.any(self.red_s < 0) or not np.allclose(self.green_s + self.red_s,
                                                                                   self.cycle_s):
            raise InputError(f"LineSignals {self.line_id!r}: need green_s, red_s >= 0 and green_s + red_s = cycle_s")

    @property
    def n_signals(self) -> int:
        """Number of signal passages on the round trip."""
        return len(self.tls_id)

    @property
    def stop_probability(self) -> np.ndarray:
        """P(stop) = red / cycle for a uniform random arrival."""
        return self.red_s / self.cycle_s

    @property
    def mean_wait_s(self) -> np.ndarray:
        """Mean wait given a stop = red / 2, s."""
        return 0.5 * self.red_s

    @property
    def expected_wait_s(self) -> np.ndarray:
        """Mean wait per passage = red^2 / (2 cycle), s."""
        return self.stop_probability * self.mean_wait_s


@functools.lru_cache(maxsize=4)
def _read_net_with_programs(net_file: str):
    import sumolib  # offline net reading

    return sumolib.net.readNet(net_file, withInternal=True, withPrograms=True)


def _program(net, tls_id: str):
    """(programID, program) that SUMO runs: the last one loaded for the TLS."""
    try:
        programs = net.getTLS(tls_id).getPrograms()
    except KeyError:
        raise InputError(f"connection controlled by unknown traffic light {tls_id!r}") from None
    if not programs:
        raise InputError(f"traffic light {tls_id!r} has no program in the net")
    pid = list(programs)[-1]
    return pid, programs[pid]


def _timing(tls_id: str, program, link_index: int) -> tuple[float, float]:
    """(cycle, green) of one link of a program, s."""
    phases = program.getPhases()
    dur = np.array([float(ph.duration) for ph in phases])
    if dur.size == 0 or not np.all(np.isfinite(dur)) or np.any(dur < 0) or dur.sum() <= 0:
        raise InputError(f"traffic light {tls_id!r}: phase durations must be finite, >= 0, sum > 0")
    states = [ph.state for ph in phases]
    if any(link_index >= len(s) for s in states):
        raise InputError(f"traffic light {tls_id!r}: link index {link_index} beyond its state strings")
    green = np.array([s[link_index] in GREEN_STATES for s in states])
    return float(dur.sum()), float(dur[green].sum())


def line_signals(built: "BuiltNetwork", line_id: str) -> LineSignals:
    """Signal passages of a line's round trip and their timing.

    Parameters
    ----------
    built : BuiltNetwork
        From :func:`sumo_nets.build.build_network`.
    line_id : str
        A line of ``built``.

    Returns
    -------
    LineSignals
        In driving order; a junction passed twice (out and back) appears twice.
    """
    line = built.line(line_id)
    net = _read_net_with_programs(str(built.net_file))
    poly = line_polyline(built, line_id)
    # the same lanes line_polyline chose, so the connection is the one the polyline follows
    objs, lanes = _choose_lanes(net, line.edges)
    rows = []
    for i in range(len(lanes) - 1):
        conn = _connection(lanes[i], objs[i + 1], lanes[i + 1])
        tls_id = conn.getTLSID()
        if not tls_id:
            continue
        link = int(conn.getTLLinkIndex())
        pid, program = _program(net, tls_id)
        cycle, green = _timing(tls_id, program, link)
        dist = float(poly.edge_start_m[i] + lanes[i].getLength() * poly.edge_scale[i])
        if dist < 0 or dist > poly.length_m + _TOL_M:  # stop line before departure / after arrival
            continue
        rows.append((dist, i, tls_id, pid, str(program.getType()), link, cycle, green))
    cols = list(zip(*rows)) if rows else [()] * 8
    dist, idx, tls, pid, ptype, link, cycle, green = cols
    cycle_a, green_a = np.asarray(cycle, float), np.asarray(green, float)
    return LineSignals(line_id, poly.length_m, np.asarray(dist, float), np.asarray(idx, np.intp), tuple(tls),
                       tuple(pid), tuple(ptype), np.asarray(link, np.intp), cycle_a, green_a, cycle_a - green_a)


def signal_places(signals: LineSignals, route: "Route") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The signals as ``(route point index, stop probability, mean wait [s])``.

    Same format as :meth:`ecp.history.LineHistory.places`: the point is the route point nearest
    the stop line, clipped to ``[1, n_points - 2]``; one place per signal passage, in driving
    order (a signal that is always green has probability 0 and adds nothing).

    Raises
    ------
    InputError
        The route is shorter than the signals' route (not the line's route).
    """
    d0 = route.distance_m - route.distance_m[0]
    if signals.n_signals and signals.distance_m[-1] > d0[-1] + 1.0:
        raise InputError(f"signal_places: line {signals.line_id!r} has a signal at "
                         f"{signals.distance_m[-1]:.1f} m, beyond the route's {d0[-1]:.1f} m")
    at = signals.distance_m
    k = np.clip(np.searchsorted(d0, at), 1, d0.size - 1)
    nearest = np.where(at - d0[k - 1] < d0[k] - at, k - 1, k)
    point = np.clip(nearest, 1, d0.size - 2).astype(np.intp)
    return point, signals.stop_probability.copy(), signals.mean_wait_s.copy()
