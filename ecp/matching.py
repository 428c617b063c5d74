"""Map matching of a position to the route (eq. 1), and a tracking matcher for on-line use."""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from . import _kernels
from .errors import InputError
from .route import Route


class Match(NamedTuple):
    """Where a position lies on the route.

    index : the segment i (between points i and i+1), the paper's I.
    distance_m : distance along the route of the foot point [m] (route's own distances).
    offset_m : shortest distance from the position to the route [m] (l_I of eq. 1).
    """

    index: int
    distance_m: float
    offset_m: float


@dataclass(frozen=True, eq=False)
class SegmentTable:
    """Segment geometry for vectorised point-to-segment distances."""

    x0: np.ndarray
    y0: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    length_m: np.ndarray
    inv_len2: np.ndarray
    d0_m: np.ndarray
    #: the seven arrays above as the rows of one (7, segments) array, for
    #: :func:`ecp._kernels.track_rows` (one array argument instead of seven per fix)
    rows: np.ndarray = None


@lru_cache(maxsize=512)
def segment_table(route: Route) -> SegmentTable:
    if not route.has_geometry:
        raise InputError(f"Route {route.name!r}: has no x/y or lon/lat, so it cannot be map-matched")
    dx, dy = np.diff(route.x_m), np.diff(route.y_m)
    length = np.hypot(dx, dy)
    inv = np.where(length > 0, 1.0 / np.maximum(length, 1e-12) ** 2, 0.0)
    rows = np.array([route.x_m[:-1], route.y_m[:-1], dx, dy, length, inv, route.distance_m[:-1]],
                    dtype=float)
    return SegmentTable(*rows, rows=rows)


def _project(seg: SegmentTable, lo: int, hi: int, x: float, y: float):
    x0, y0, dx, dy = seg.x0[lo:hi], seg.y0[lo:hi], seg.dx[lo:hi], seg.dy[lo:hi]
    rx, ry = x - x0, y - y0
    t = np.clip((rx * dx + ry * dy) * seg.inv_len2[lo:hi], 0.0, 1.0)
    ex, ey = rx - t * dx, ry - t * dy
    return ex * ex + ey * ey, seg.d0_m[lo:hi] + t * seg.length_m[lo:hi]


def match_nearest(route: Route, x_m: float, y_m: float) -> Match:
    r"""Eq. (1): the segment with the shortest Euclidean distance to the position, over all.

    .. math:: I = \arg\min_i l_i
    """
    seg = segment_table(route)
    l2, s = _project(seg, 0, seg.x0.size, x_m, y_m)
    i = int(np.argmin(l2))
    return Match(i, float(s[i]), math.sqrt(float(l2[i])))


#: Floats of a tracker's state: the last match (segment, distance, offset), off route,
#: jumped, the pending jump's distance (nan: none) and its count.
TRACKER_STATE = 7


def _state_field(k: int, cast):
    """A tracker attribute kept ``k`` floats into its state, read as ``cast``."""
    def get(self):
        return cast(self._s[self._o + k])

    def set_(self, value):
        self._s[self._o + k] = value
    return property(get, set_)


class RouteTracker:
    """On-line map matching that follows the bus along its route.

    Each fix is matched within a window around where the bus should be by now (last match
    plus speed times elapsed time), minimising

    .. math:: l^2 + ((s - s_{pred}) / k)^2

    with l the distance to a segment, s the distance along the route of the foot point and
    k = 10 (the along-track term only breaks ties between passes of similar distance), and never further back than ``gps_noise_m`` behind the last match. So a route that
    passes the same street twice, in either direction, or loops back to its start, is
    matched to the pass the bus is on. A fix further than ``off_route_m`` from the window is
    tried against the whole route (eq. 1): if that finds the route ahead of the bus for three
    fixes in a row (it skipped ahead, e.g. after a teleport), the tracker jumps there;
    otherwise (a GPS outlier, or a bus that left its route) the last match is held and
    :attr:`off_route` is set.

    Parameters
    ----------
    route : the route, with geometry.
    gps_noise_m : how far a fix may fall behind the last match [m].
    off_route_m : distance from the route beyond which a fix is off the route [m].
    lookahead_m : minimum search window ahead of the predicted position [m].
    """

    ALONG_TRACK_WEIGHT = 0.1  # 1/k
    CONFIRM_FIXES = 3

    def __init__(self, route: Route, *, gps_noise_m: float = 10.0, off_route_m: float = 40.0,
                 lookahead_m: float = 60.0, state: np.ndarray | None = None,
                 state_offset: int = 0) -> None:
        for name, value in (("gps_noise_m", gps_noise_m), ("off_route_m", off_route_m),
                            ("lookahead_m", lookahead_m)):
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"RouteTracker.{name}: must be finite and > 0, got {value!r}")
        self.route = route
        self._seg = segment_table(route)
        self.gps_noise_m = gps_noise_m
        self.off_route_m = off_route_m
        self.lookahead_m = lookahead_m
        # The mutable state is TRACKER_STATE floats at ``state_offset`` of ``state``, so that
        # an OnlineECP keeps it in its own state row, which the compiled update
        # (ecp._step_kernel) writes; the same array object, not a view, so that copies keep
        # the two together.
        self._s = np.zeros(TRACKER_STATE) if state is None else state
        self._o = state_offset
        self.last = Match(0, float(route.distance_m[0]), 0.0)
        self.off_route = False
        self.jumped = False
        self._pending = None
        self._pending_count = 0

    # the state, as the rows of ecp._step_kernel's T_* fields hold it (None as nan)
    @property
    def last(self) -> Match:
        s, o = self._s, self._o
        return Match(int(s[o]), float(s[o + 1]), float(s[o + 2]))

    @last.setter
    def last(self, m: Match) -> None:
        s, o = self._s, self._o
        s[o], s[o + 1], s[o + 2] = m

    off_route = _state_field(3, bool)
    jumped = _state_field(4, bool)
    _pending_count = _state_field(6, int)

    @property
    def _pending(self) -> float | None:
        v = float(self._s[self._o + 5])
        return None if math.isnan(v) else v

    @_pending.setter
    def _pending(self, value: float | None) -> None:
        self._s[self._o + 5] = math.nan if value is None else value

    def match(self, x_m: float, y_m: float, speed_mps: float = 0.0, dt_s: float = 1.0) -> Match:
        """Match one fix; returns the match (the held last match when off the route)."""
        seg = self._seg
        s_last = self.last.distance_m
        s_pred = s_last + max(speed_mps, 0.0) * max(dt_s, 0.0)
        s_min = s_last - self.gps_noise_m
        # window: from s_min to lookahead_m beyond twice the predicted advance
        k, l2, s = _kernels.track_rows(seg.rows, s_min, 2.0 * s_pred - s_last + self.lookahead_m,
                                         x_m, y_m, s_pred, self.ALONG_TRACK_WEIGHT)
        self.jumped = False
        if k >= 0 and l2 <= self.off_route_m ** 2:
            self.off_route = False
            self._pending, self._pending_count = None, 0
            self.last = Match(int(k), float(s), math.sqrt(l2))
            return self.last
        best = match_nearest(self.route, x_m, y_m)
        candidate = best.offset_m <= self.off_route_m and best.distance_m >= s_min
        # A single outlier fix must not move the bus to another pass of the same street: a
        # jump needs CONFIRM_FIXES consecutive fixes that agree on a place ahead.
        if candidate and self._pending is not None and \
                abs(best.distance_m - self._pending) <= self.lookahead_m + 2.0 * max(speed_mps, 0.0) * dt_s:
            self._pending_count += 1
        elif candidate:
            self._pending_count = 1
        else:
            self._pending_count = 0
        self._pending = best.distance_m if candidate else None
        if self._pending_count >= self.CONFIRM_FIXES:
            self.off_route = False
            self.jumped = True
            self.last = best
            self._pending, self._pending_count = None, 0
            return best
        self.off_route = True
        return Match(self.last.index, self.last.distance_m, best.offset_m)
