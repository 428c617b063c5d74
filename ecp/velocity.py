"""Velocity-profile prediction over the remaining route (eqs. 2-8)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import _kernels
from .energy import MAX_SPEED_MPS, segment_kinematics
from .errors import InputError
from .params import BusParams
from .route import Route
from .tables import prediction_tables


@dataclass(frozen=True, eq=False)
class VelocityProfile:
    """A predicted profile at the route points ``start_index..N-1``.

    Attributes
    ----------
    distance_m : distance of the points along the route [m] (the route's own values).
    speed_mps : predicted speed [m/s]; the first value is the measured speed.
    time_s : predicted arrival time [s], 0 at the first point (eq. 8).
    segment_grade : grade of the segments [-], or None on a flat route.
    start_index : the matched point I.
    """

    distance_m: np.ndarray
    speed_mps: np.ndarray
    time_s: np.ndarray
    segment_grade: Optional[np.ndarray]
    start_index: int


def envelope_after_sq(tables, index: int, stop: Optional[int] = None) -> np.ndarray:
    """The profile at points index+1 .. stop (default N-1) with no measured speed [m^2/s^2].

    The forward cones of the envelope after I (a running minimum) and the backward
    envelope: what eqs. (5)-(7) give when the speed at I does not bind.
    """
    end = tables.d_m.size if stop is None else stop + 1
    fwd = tables.accel2_mps2 * tables.d_m[index + 1:end] \
        + np.minimum.accumulate(tables.q_m2ps2[index + 1:end])
    return np.minimum(fwd, tables.backward_m2ps2[index + 1:end])


def predicted_speed_sq(tables, index: int, speed_mps: float, stop: Optional[int] = None):
    """Squared predicted speed at points index+1 .. stop (default N-1) [m^2/s^2].

    The measured speed's cone :math:`v_v^2 + 2 a_{acc}(d_j - d_I)` against
    :func:`envelope_after_sq`: eqs. (5)-(7) with :math:`v_I = v_v` kept and :math:`v_N = 0`.
    """
    end = tables.d_m.size if stop is None else stop + 1
    own = speed_mps * speed_mps + tables.accel2_mps2 * (tables.d_m[index + 1:end]
                                                        - tables.d_m[index])
    return np.maximum(np.minimum(own, envelope_after_sq(tables, index, stop)), 0.0)


def predict_velocity(route: Route, index: int, speed_mps: float,
                     params: BusParams = BusParams()) -> VelocityProfile:
    """Predict the velocity profile from point ``index`` to the end of the route.

    Parameters
    ----------
    route : the route.
    index : the matched point I (eq. 1), 0 <= index < N.
    speed_mps : the measured speed v_v [m/s], in [0, MAX_SPEED_MPS] (else InputError).
    params : prediction limits a_x,acc, a_x,dec, a_y,max (Table I).

    Returns
    -------
    VelocityProfile over points index..N-1.

    Notes
    -----
    Envelope (2)-(4), forward pass (5) from :math:`v_I = v_v` (6), backward pass (7) from
    :math:`v_N = 0` down to point I+1, arrival times (8). The measured speed is kept at I
    even where it exceeds the envelope or the deceleration limit towards I+1.

    One compiled pass over the points (:func:`ecp._kernels.profile`), bit-equal to the numpy
    statement :func:`profile_numpy`.
    """
    n = route.n_points
    if not (0 <= int(index) < n):
        raise InputError(f"predict_velocity: index {index} outside the route's 0..{n - 1}")
    if not (isinstance(speed_mps, (int, float, np.floating)) and math.isfinite(speed_mps)
            and 0 <= speed_mps <= MAX_SPEED_MPS):
        raise InputError(f"predict_velocity: speed_mps must be finite and in [0, {MAX_SPEED_MPS:g}] m/s, "
                         f"got {speed_mps!r}")
    index = int(index)
    tables = prediction_tables(route, params)
    speed, time = _kernels.profile(route.distance_m, tables.d_m, tables.q_m2ps2,
                                   tables.backward_m2ps2, tables.accel2_mps2, index,
                                   float(speed_mps), params.accel_limit_mps2,
                                   params.decel_limit_mps2)
    grade = route.segment_grade()
    return VelocityProfile(route.distance_m[index:], speed, time,
                           None if grade is None else grade[index:], index)


def profile_numpy(route: Route, index: int, speed_mps: float,
                  params: BusParams = BusParams()) -> tuple[np.ndarray, np.ndarray]:
    """(speed [m/s], time [s]) of :func:`predict_velocity` by whole-array numpy calls.

    The vectorised statement of eqs. (5)-(8) that the compiled :func:`ecp._kernels.profile`
    follows operation by operation; kept as its reference (tests hold the two bit-equal).
    No input checks.
    """
    tables = prediction_tables(route, params)
    speed = np.concatenate([[float(speed_mps)],
                            np.sqrt(predicted_speed_sq(tables, index, speed_mps))])
    _, _, dt = segment_kinematics(route.distance_m[index:], speed, params.accel_limit_mps2,
                                  params.decel_limit_mps2)
    return speed, np.concatenate([[0.0], np.cumsum(dt)])
