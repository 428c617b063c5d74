r"""Live probe speeds per road segment and the extra trip time they predict.

An operator can buy live mean speeds per road segment (probe data: the floating-car speeds a
traffic-data provider aggregates per segment); in SUMO the same thing is the mean speed of the
vehicles on an edge. Two pure models turn them into an expected delay of a bus:

* :class:`ProbeSpeeds` keeps per edge a short-term ("now") and a long-term ("usual")
  vehicle-weighted, exponentially forgetting mean of the probe speed, and gives their ratio
  usual/now: the factor by which the probe travel time on the edge is longer than usual.
* :class:`CongestionDelay` adds up, over the route edges still ahead of a bus, the bus's usual
  time on the edge times how much longer than usual the edge takes today:

  .. math:: \Delta T(d) = \phi_{e(d)}(d)\, T_{e(d)} \max(0, r_{e(d)} - 1)
            + \sum_{e > e(d)} T_e \max(0, r_e - 1)

  with :math:`T_e` the bus's usual time on edge e (:func:`bus_time_per_edge_s` from completed
  trips), :math:`r_e` the probe ratio and :math:`\phi` the fraction of the current edge still
  ahead. The sum is a suffix sum: a query costs one bisection.

Route edges are spans of the route-distance coordinate of the ECP route: edge e covers
``[edge_start_m[e], edge_start_m[e + 1])`` (its lane and the junction after it), clipped to
``[0, route_length_m]`` (see :func:`sumo_nets.lines.edge_offsets`). Nothing here imports
libsumo.
"""
from __future__ import annotations

import bisect
import math
from typing import Optional

import numpy as np

from .errors import InputError

__all__ = ["CongestionDelay", "ProbeSpeeds", "bus_time_per_edge_s", "edge_spans_m"]

#: Probe speeds below this are taken as this in the ratio [m/s]: a standing queue reads 0 m/s,
#: and usual/0 is no travel time.
MIN_PROBE_SPEED_MPS = 1.0


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name}: must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name}: must be finite and > 0, got {value!r}")
    return float(value)


def _vector(name: str, value, n: Optional[int] = None) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: must be an array of numbers") from None
    if a.ndim != 1 or (n is not None and a.size != n):
        want = "a 1-D array" if n is None else f"shape ({n},)"
        raise InputError(f"{name}: must be {want}, got shape {a.shape}")
    return a


class ProbeSpeeds:
    r"""Per edge, the probe speed now and as usual: two vehicle-weighted forgetting means.

    Parameters
    ----------
    n_edges : number of edges (the order of every array passed in).
    tau_now_s : forgetting time of the "now" mean [s].
    tau_usual_s : forgetting time of the "usual" mean [s].
    usual_mps : optional (n_edges,) usual speeds given from outside (e.g. historical probe
        speeds at this time of day) [m/s]; NaN where unknown. Replaces the long mean.
    min_speed_mps : floor of both speeds in :meth:`ratio` [m/s].

    Notes
    -----
    At each poll k (time :math:`t_k`, speed :math:`v_{e,k}`, vehicle count :math:`n_{e,k}`)
    each mean is updated with :math:`a = \exp(-(t_k - t_{k-1})/\tau)`:

    .. math:: W_e \leftarrow a W_e + n_{e,k}, \qquad
              \bar v_e \leftarrow \frac{a W_e^{old} \bar v_e + n_{e,k} v_{e,k}}{W_e}

    so a poll's weight is the number of vehicles it saw, decaying as :math:`e^{-\Delta t/\tau}`.
    An edge with no vehicle keeps its mean (only its weight decays, so the next reading counts
    more). The ratio is

    .. math:: r_e = \max(\bar v^{usual}_e, v_{min}) / \max(\bar v^{now}_e, v_{min})

    the probe travel time now over the usual one; 1 where an edge has no data yet.
    """

    def __init__(self, n_edges: int, *, tau_now_s: float = 180.0, tau_usual_s: float = 1800.0,
                 usual_mps=None, min_speed_mps: float = MIN_PROBE_SPEED_MPS) -> None:
        if isinstance(n_edges, bool) or not isinstance(n_edges, (int, np.integer)) or n_edges < 1:
            raise InputError(f"ProbeSpeeds.n_edges: must be an integer >= 1, got {n_edges!r}")
        self.n_edges = int(n_edges)
        self.tau_now_s = _positive("ProbeSpeeds.tau_now_s", tau_now_s)
        self.tau_usual_s = _positive("ProbeSpeeds.tau_usual_s", tau_usual_s)
        self.min_speed_mps = _positive("ProbeSpeeds.min_speed_mps", min_speed_mps)
        n = self.n_edges
        self._now = np.zeros(n)
        self._w_now = np.zeros(n)
        self._usual = np.zeros(n)
        self._w_usual = np.zeros(n)
        self._seen = np.zeros(n, dtype=bool)
        self._given = None
        if usual_mps is not None:
            u = _vector("ProbeSpeeds.usual_mps", usual_mps, n)
            if np.any(np.isinf(u)) or np.any(u[np.isfinite(u)] < 0):
                raise InputError("ProbeSpeeds.usual_mps: must be >= 0 and finite (NaN = unknown)")
            self._given = u.copy()
        self.time_s: Optional[float] = None  #: time of the last update [s]

    def update(self, time_s: float, speed_mps, vehicles) -> None:
        """Take one poll: (n_edges,) mean speeds [m/s] and vehicle counts (NaN speed allowed
        where the count is 0)."""
        if isinstance(time_s, bool) or not isinstance(time_s, (int, float, np.integer, np.floating)) \
                or not math.isfinite(time_s):
            raise InputError(f"ProbeSpeeds.update time_s: must be a finite number, got {time_s!r}")
        if self.time_s is not None and time_s < self.time_s:
            raise InputError(f"ProbeSpeeds.update time_s: {time_s} s is before the last update "
                             f"({self.time_s} s)")
        v = _vector("ProbeSpeeds.update speed_mps", speed_mps, self.n_edges)
        n = _vector("ProbeSpeeds.update vehicles", vehicles, self.n_edges)
        if not np.all(np.isfinite(n)) or np.any(n < 0):
            raise InputError("ProbeSpeeds.update vehicles: must be finite and >= 0")
        has = n > 0
        if not np.all(np.isfinite(v[has])) or np.any(v[has] < 0):
            raise InputError("ProbeSpeeds.update speed_mps: must be finite and >= 0 where vehicles > 0")
        dt = 0.0 if self.time_s is None else float(time_s) - self.time_s
        vn = np.where(has, v, 0.0) * n
        self._now, self._w_now = _forget(self._now, self._w_now, vn, n, has,
                                         math.exp(-dt / self.tau_now_s))
        self._usual, self._w_usual = _forget(self._usual, self._w_usual, vn, n, has,
                                             math.exp(-dt / self.tau_usual_s))
        self._seen |= has
        self.time_s = float(time_s)

    @property
    def now_mps(self) -> np.ndarray:
        """Short-term mean probe speed per edge [m/s]; NaN where no vehicle was seen yet."""
        return np.where(self._seen, self._now, np.nan)

    @property
    def usual_mps(self) -> np.ndarray:
        """Usual probe speed per edge [m/s] (the given one, else the long mean); NaN unknown."""
        if self._given is not None:
            return self._given.copy()
        return np.where(self._seen, self._usual, np.nan)

    @property
    def has_data(self) -> np.ndarray:
        """(n_edges,) bool: the edge has a "now" and a "usual" speed."""
        return self._seen & np.isfinite(self.usual_mps)

    @property
    def weight_now(self) -> np.ndarray:
        """Vehicle weight behind each "now" mean: forgotten vehicle count :math:`W_e` [-]."""
        return self._w_now.copy()

    def ratio(self, min_weight: float = 0.0) -> np.ndarray:
        """Usual over now speed per edge (>= 1: slower than usual); 1 where there is no data,
        or where the "now" mean rests on less than ``min_weight`` (forgotten) vehicles."""
        if not (math.isfinite(min_weight) and min_weight >= 0):
            raise InputError(f"ProbeSpeeds.ratio min_weight: must be finite and >= 0, got {min_weight!r}")
        floor = self.min_speed_mps
        ok = self.has_data & (self._w_now >= min_weight)
        usual = np.maximum(np.where(ok, self.usual_mps, 1.0), floor)
        now = np.maximum(np.where(ok, self._now, 1.0), floor)
        return np.where(ok, usual / now, 1.0)


def _forget(mean, weight, vn, n, has, a):
    """One step of a vehicle-weighted forgetting mean (see :class:`ProbeSpeeds`)."""
    old = a * weight
    new_w = old + n
    with np.errstate(invalid="ignore", divide="ignore"):
        new_mean = np.where(has, (old * mean + vn) / new_w, mean)
    return new_mean, new_w


def edge_spans_m(edge_start_m, route_length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(start, end) of each route edge's span along the route, clipped to [0, length] [m].

    Raises
    ------
    InputError
        ``edge_start_m`` not finite and strictly increasing, or its last value not below
        ``route_length_m``.
    """
    length = _positive("route_length_m", route_length_m)
    s = _vector("edge_start_m", edge_start_m)
    if s.size < 1 or not np.all(np.isfinite(s)) or np.any(np.diff(s) <= 0):
        raise InputError("edge_start_m: must be finite and strictly increasing (one per route edge)")
    if s[-1] >= length:
        raise InputError(f"edge_start_m: the last edge starts at {s[-1]} m, not before "
                         f"route_length_m ({length} m)")
    ends = np.concatenate([s[1:], [length]])
    return np.clip(s, 0.0, length), np.clip(ends, 0.0, length)


def bus_time_per_edge_s(distance_m, time_s, edge_start_m, route_length_m: float, *,
                        coverage_tol_m: float = 50.0) -> np.ndarray:
    r"""Time a bus spent on each route edge's span in one completed trip [s].

    Parameters
    ----------
    distance_m : (n,) matched route distance of the trip's samples [m] (ECP's ``distance_m``).
    time_s : (n,) their times [s], increasing.
    edge_start_m, route_length_m : the route's edges (:func:`edge_spans_m`).
    coverage_tol_m : how far from the route's start and end the first and last samples may be
        [m]; a trip that does not cover the route is refused.

    Returns
    -------
    (n_edges,) time [s]; dwell at stops and waits are in the span where the bus stood.

    Notes
    -----
    The bus reaches boundary b at the first time its (running-maximum) distance gets to b,
    linear between the two samples around it:

    .. math:: t(b) = t_{k-1} + (t_k - t_{k-1}) \frac{b - d_{k-1}}{d_k - d_{k-1}},
              \quad d_{k-1} < b \le d_k

    and :math:`T_e = t(\mathrm{end}_e) - t(\mathrm{start}_e)`. Taking the first arrival puts a
    standstill on a boundary into the edge after it.
    """
    d = _vector("bus_time_per_edge_s distance_m", distance_m)
    t = _vector("bus_time_per_edge_s time_s", time_s, d.size)
    if d.size < 2:
        raise InputError("bus_time_per_edge_s distance_m: needs at least 2 samples")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(t))):
        raise InputError("bus_time_per_edge_s distance_m/time_s: must be finite")
    if np.any(np.diff(t) <= 0):
        raise InputError("bus_time_per_edge_s time_s: must increase strictly")
    lo, hi = edge_spans_m(edge_start_m, route_length_m)
    tol = _positive("coverage_tol_m", coverage_tol_m)
    d = np.maximum.accumulate(d)  # a matched position may jitter back; the bus does not
    if d[0] > tol or d[-1] < float(route_length_m) - tol:
        raise InputError(f"bus_time_per_edge_s distance_m: samples cover {d[0]:.1f}-{d[-1]:.1f} m "
                         f"of a {float(route_length_m):.1f} m route (tolerance {tol} m)")
    b = np.clip(np.concatenate([lo, hi[-1:]]), d[0], d[-1])
    k = np.clip(np.searchsorted(d, b, side="left"), 1, d.size - 1)
    d0, d1 = d[k - 1], d[k]
    frac = np.where(d1 > d0, (b - d0) / np.where(d1 > d0, d1 - d0, 1.0), 1.0)
    tb = t[k - 1] + np.clip(frac, 0.0, 1.0) * (t[k] - t[k - 1])
    tb[b <= d[0]] = t[0]
    return np.diff(tb)


class CongestionDelay:
    r"""Expected extra time of the rest of a trip from today's congestion [s].

    Parameters
    ----------
    edge_start_m, route_length_m : the route's edges (:func:`edge_spans_m`).
    usual_bus_time_s : (n_edges,) the bus's usual time on each edge [s], stops and dwell
        included (e.g. the median of :func:`bus_time_per_edge_s` over recent trips).

    Notes
    -----
    Model assumption: the bus's time on an edge scales as the probe travel time does,
    :math:`T_e^{today} = T_e\, r_e` (congestion slows the bus as it slows the cars), and only
    the slowing counts: an edge faster than usual (:math:`r_e < 1`) gives no negative delay,
    because the bus's time there is mostly stops, dwell and signals that free-flowing cars do
    not shorten. Stops and dwell are in :math:`T_e`, so the delay scales them too; that
    overstates a congested edge with a long dwell. The current edge e(d) counts by the
    fraction of its span still ahead, :math:`\phi = (\mathrm{end}_e - d)/(\mathrm{end}_e -
    \mathrm{start}_e)`, so the delay is continuous and non-increasing along the route for
    fixed ratios.
    """

    def __init__(self, edge_start_m, route_length_m: float, usual_bus_time_s) -> None:
        self._lo, self._hi = edge_spans_m(edge_start_m, route_length_m)
        n = self._lo.size
        u = _vector("CongestionDelay.usual_bus_time_s", usual_bus_time_s, n)
        if not np.all(np.isfinite(u)) or np.any(u < 0):
            raise InputError("CongestionDelay.usual_bus_time_s: must be finite and >= 0")
        self.usual_bus_time_s = u.copy()
        self.route_length_m = float(route_length_m)
        self._lo_list = self._lo.tolist()
        self._hi_list = self._hi.tolist()
        self.set_ratio(np.ones(n))

    @property
    def n_edges(self) -> int:
        return self._lo.size

    def set_ratio(self, ratio) -> None:
        """New probe ratios (n_edges,) usual/now [-]: rebuilds the suffix sums (O(n))."""
        r = _vector("CongestionDelay.set_ratio ratio", ratio, self.n_edges)
        if not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise InputError("CongestionDelay.set_ratio ratio: must be finite and > 0")
        self.extra_s = self.usual_bus_time_s * np.maximum(0.0, r - 1.0)
        self._suffix = np.concatenate([np.cumsum(self.extra_s[::-1])[::-1], [0.0]])
        self._extra_list = self.extra_s.tolist()
        self._suffix_list = self._suffix.tolist()

    def delay_s(self, distance_m: float) -> float:
        """Expected extra time [s] of the route ahead of ``distance_m`` (O(log n_edges))."""
        d = float(distance_m)
        if not math.isfinite(d):
            raise InputError(f"CongestionDelay.delay_s distance_m: must be finite, got {distance_m!r}")
        e = bisect.bisect_right(self._lo_list, d) - 1
        if e < 0:
            return self._suffix_list[0]
        lo, hi = self._lo_list[e], self._hi_list[e]
        ahead = 0.0 if hi <= lo else min(1.0, max(0.0, (hi - d) / (hi - lo)))
        return self._extra_list[e] * ahead + self._suffix_list[e + 1]

    def delay_series(self, distance_m) -> np.ndarray:
        """:meth:`delay_s` at each of an array of distances [m] (vectorised)."""
        d = np.asarray(distance_m, dtype=float)
        if not np.all(np.isfinite(d)):
            raise InputError("CongestionDelay.delay_series distance_m: must be finite")
        e = np.searchsorted(self._lo, d, side="right") - 1
        before = e < 0
        e = np.maximum(e, 0)
        lo, hi = self._lo[e], self._hi[e]
        span = hi - lo
        ahead = np.where(span > 0, np.clip((hi - d) / np.where(span > 0, span, 1.0), 0.0, 1.0), 0.0)
        out = self.extra_s[e] * ahead + self._suffix[e + 1]
        return np.where(before, self._suffix[0], out)
