r"""State-free quantities of a route and parameter set, computed once and shared by all buses.

Notes
-----
In squared speed :math:`u = v^2` over distance, the forward pass (5) and the backward pass
(7) are min-plus recurrences:

.. math:: u^{acc}_{i+1} = \min(u^{acc}_i + 2 a_{acc} \Delta d_i,\; u_{max,i+1}), \qquad
          u_{i-1} = \min(u_i + 2 |a_{dec}| \Delta d_{i-1},\; u^{acc}_{i-1})

whose solutions are cumulative minima of cones,
:math:`u^{acc}_j = 2 a_{acc} d_j + \min_{k \le j}(u_{max,k} - 2 a_{acc} d_k)` and
:math:`u_j = \min(u^{acc}_j, B_j)` with the backward envelope
:math:`B_j = \min_{k \ge j}(u_{max,k} + 2|a_{dec}| d_k) - 2|a_{dec}| d_j`. These vectorise,
and every term except the measured speed's own cone is independent of the bus's state.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .params import BusParams
from .route import Route


@dataclass(frozen=True, eq=False)
class PredictionTables:
    """Precomputed arrays for one (route, params) pair; all arrays have one value per point.

    Attributes
    ----------
    d_m : distance from the first point [m].
    seg_len_m : segment lengths [m], (N-1,).
    umax_m2ps2 : squared envelope speed v_max^2 of eq. (4) [m^2/s^2].
    q_m2ps2 : umax - 2 a_acc d, whose running minimum gives the forward pass.
    backward_m2ps2 : the backward envelope B.
    forward_m2ps2 : the forward pass from the first point with no measured speed.
    free_m2ps2 : the state-free profile min(forward, backward): the prediction for a bus that
        starts from rest at a stop.
    next_stop : index of the first stop strictly after each point (N-1 for the last).
    accel2_mps2, decel2_mps2 : 2 a_acc and 2 |a_dec|.
    """

    d_m: np.ndarray
    seg_len_m: np.ndarray
    umax_m2ps2: np.ndarray
    q_m2ps2: np.ndarray
    backward_m2ps2: np.ndarray
    forward_m2ps2: np.ndarray
    free_m2ps2: np.ndarray
    next_stop: np.ndarray
    accel2_mps2: float
    decel2_mps2: float


def envelope_speed_sq(route: Route, params: BusParams) -> np.ndarray:
    r"""Squared maximum-velocity envelope, eqs. (2)-(4) [m^2/s^2].

    .. math:: v_{max,i} = \min(v_{leg,i}, \sqrt{a_{y,max}/|c_i|}, v_{stop,i})
    """
    curv = np.abs(route.curvature_per_m)
    with np.errstate(divide="ignore", over="ignore"):  # c = 0 or subnormal: no corner limit
        u_curv = np.where(curv > 0, params.lateral_accel_limit_mps2 / curv, np.inf)
    umax = np.minimum(route.speed_limit_mps ** 2, u_curv)
    return np.where(route.is_stop, 0.0, umax)


def _build(route: Route, params: BusParams) -> PredictionTables:
    d = route.distance_m - route.distance_m[0]
    a2 = 2.0 * params.accel_limit_mps2
    b2 = -2.0 * params.decel_limit_mps2
    umax = envelope_speed_sq(route, params)
    q = umax - a2 * d
    forward = np.maximum(a2 * d + np.minimum.accumulate(q), 0.0)
    backward = np.maximum(np.minimum.accumulate((umax + b2 * d)[::-1])[::-1] - b2 * d, 0.0)
    stops = np.flatnonzero(route.is_stop)
    n = d.size
    next_stop = stops[np.minimum(np.searchsorted(stops, np.arange(n), side="right"), stops.size - 1)]
    arrays = dict(d_m=d, seg_len_m=np.diff(d), umax_m2ps2=umax, q_m2ps2=q,
                  backward_m2ps2=backward, forward_m2ps2=forward,
                  free_m2ps2=np.minimum(forward, backward), next_stop=next_stop)
    for arr in arrays.values():
        arr.setflags(write=False)
    return PredictionTables(**arrays, accel2_mps2=a2, decel2_mps2=b2)


@lru_cache(maxsize=512)
def prediction_tables(route: Route, params: BusParams) -> PredictionTables:
    """The tables of a (route, params) pair, cached: buses on the same line share them."""
    return _build(route, params)
