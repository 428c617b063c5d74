"""Prediction-error metrics of the paper: PE (16) and WAPE (17)."""
from __future__ import annotations

import numpy as np

from .errors import InputError


def prediction_error(trip_energy_j, final_energy_j: float) -> np.ndarray:
    """Prediction error PE [-] of trip-energy predictions, eq. (16).

    .. math:: PE(d_i) = |E_{trip}(d_i) - E_{consumed}(t_{end})| / E_{consumed}(t_{end})
    """
    final = float(final_energy_j)
    if not np.isfinite(final) or final == 0.0:
        raise InputError(f"prediction_error: final_energy_j must be finite and non-zero, got {final}")
    return np.abs(np.asarray(trip_energy_j, float) - final) / abs(final)


def wape_percent(distance_m, trip_energy_j, final_energy_j: float) -> float:
    r"""Weighted average prediction error [%], eq. (17).

    Parameters
    ----------
    distance_m : (n,) travelled distance d_i at each prediction [m], from the trip start.
    trip_energy_j : (n,) predicted trip energy E_trip(d_i) [J].
    final_energy_j : measured energy of the whole trip E_consumed(t_end) [J].

    Notes
    -----
    .. math:: WAPE = \frac{\sum_i w_i PE(d_i)}{\sum_i w_i}, \quad w_i = 1 - d_i / d_N

    with :math:`d_N` the largest travelled distance (the trip's length). Predictions at the
    start weigh most, those at the end nothing.
    """
    d = np.asarray(distance_m, float)
    e = np.asarray(trip_energy_j, float)
    if d.shape != e.shape or d.ndim != 1 or d.size < 2:
        raise InputError("wape_percent: distance_m and trip_energy_j must be 1-D, equal length >= 2")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(e))):
        raise InputError("wape_percent: distance_m and trip_energy_j must be finite")
    d_end = float(d.max())
    if d_end <= 0:
        raise InputError("wape_percent: the trip has no length (all distances <= 0)")
    w = 1.0 - d / d_end
    if w.sum() <= 0:
        raise InputError("wape_percent: all weights are zero")
    return float(100.0 * np.sum(w * prediction_error(e, final_energy_j)) / np.sum(w))


def wape_at_points_percent(points_m, sample_distance_m, trip_energy_j, final_energy_j: float) -> float:
    """WAPE (17) over route points from predictions sampled in time [%].

    The paper evaluates eq. (17) at the route points. A bus sampled every time step stands
    still at stops and lights, which would weigh those places by their dwell; here each
    route point ``d_i`` takes the first prediction made at or beyond it.

    Parameters
    ----------
    points_m : (N,) distances of the route points from the trip start [m].
    sample_distance_m : (n,) travelled distance at each prediction [m], in time order.
    trip_energy_j : (n,) E_trip at each prediction [J].
    final_energy_j : the trip's measured energy [J].
    """
    d = np.maximum.accumulate(np.asarray(sample_distance_m, float))
    e = np.asarray(trip_energy_j, float)
    pts = np.asarray(points_m, float)
    if d.shape != e.shape or d.size < 1:
        raise InputError("wape_at_points_percent: sample_distance_m and trip_energy_j must be "
                         "1-D of equal length >= 1")
    pts = pts[pts <= d[-1]]
    k = np.minimum(np.searchsorted(d, pts, side="left"), d.size - 1)
    return wape_percent(pts, e[k], final_energy_j)
