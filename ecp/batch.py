"""The remaining energy (13) for many positions or bus states at once.

Two batched forms of ``remaining_energy_j(predict_velocity(route, I, v, params), m)``:

* :func:`remaining_energy_along_j`: one fixed profile, the energy still to drive from each of
  its points. The remaining energy from point k is the suffix sum of the segment energies
  k..n-2, so all points cost one pass and one cumulative sum.
* :func:`remaining_energy_batch_j`: many bus states (matched point, speed, mass) on one route,
  each with its own predicted profile, as a planner or an operator evaluates every trip of a
  timetable. Beyond the few points where a state's measured speed binds, every profile is the
  route's state-free profile (see :mod:`ecp.tables`), so each state costs its short
  state-dependent head plus one look-up in the state-free suffix sums, computed once per
  distinct mass (the method of :class:`ecp.online.OnlineECP`).

Trips on different routes are batched per route.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import _kernels
from .energy import (check_mass_kg, check_speed_mps, remaining_energy_j, segment_energy_j,
                     segment_kinematics, triangle_time_s)
from .errors import InputError
from .loss import LossMap
from .params import GRAVITY_MPS2, BusParams
from .route import Route
from .tables import prediction_tables
from .velocity import predict_velocity


def remaining_energy_along_j(profile, mass_kg: float, params: BusParams = BusParams()) -> np.ndarray:
    r"""Energy still to drive from each point of one fixed profile [J].

    Parameters
    ----------
    profile : a :class:`ecp.velocity.VelocityProfile` over n points.
    mass_kg : vehicle mass [kg], in (0, :data:`ecp.energy.MAX_MASS_KG`].
    params : the vehicle model.

    Returns
    -------
    numpy.ndarray (n,) [J]: element k is :math:`\sum_{i \ge k} P_{inv,i} \Delta t_i`, the
    energy of the profile from its point k to its end; element 0 is
    :func:`ecp.energy.remaining_energy_j` of the profile (to rounding), the last is 0.

    Notes
    -----
    The profile is not re-predicted from each point (that is :func:`remaining_energy_batch_j`):
    this answers "how much of this plan's energy is left at point k".
    """
    check_mass_kg(mass_kg, "remaining_energy_along_j")
    e = segment_energy_j(profile.distance_m, profile.speed_mps, float(mass_kg), params,
                         profile.segment_grade)
    out = np.zeros(e.size + 1)
    out[:-1] = np.cumsum(e[::-1])[::-1]
    return out


@dataclass(frozen=True, eq=False)
class _FreeProfile:
    """State-free kinematics of one (route, params) pair, for the per-mass suffix sums."""

    speed_mps: np.ndarray      # (N,) state-free speed [m/s]
    kinematics: tuple          # (v_seg, accel, dt, seg_len, grade) of its segments
    triangle_s: np.ndarray     # (N-1,) rest-to-rest time of each segment [s]
    suffix_time_s: np.ndarray  # (N,) time from each point to the end [s]


@lru_cache(maxsize=128)
def _free_profile(route: Route, params: BusParams) -> _FreeProfile:
    t = prediction_tables(route, params)
    free = np.sqrt(t.free_m2ps2)
    v, a, dt = segment_kinematics(t.d_m, free, params.accel_limit_mps2, params.decel_limit_mps2)
    grade = route.segment_grade()
    kin = (v, a, dt, t.seg_len_m, np.empty(0) if grade is None else grade)
    return _FreeProfile(free, kin,
                        triangle_time_s(t.seg_len_m, params.accel_limit_mps2, params.decel_limit_mps2),
                        np.concatenate([np.cumsum(dt[::-1])[::-1], [0.0]]))


def _states(route: Route, index, speed_mps, mass_kg):
    """Index, speed and mass broadcast to (k,) and checked; one-line InputError otherwise."""
    try:
        i, v, m = np.broadcast_arrays(np.asarray(index), np.asarray(speed_mps, dtype=float),
                                      np.asarray(mass_kg, dtype=float))
    except ValueError:
        raise InputError("remaining_energy_batch_j: index, speed_mps and mass_kg must broadcast "
                         "to one shape") from None
    if i.ndim > 1:
        raise InputError(f"remaining_energy_batch_j: states must be 0-D or 1-D, got shape {i.shape}")
    if i.size and not np.issubdtype(i.dtype, np.integer):
        raise InputError("remaining_energy_batch_j: index must be integers (route points)")
    i = np.ascontiguousarray(i.reshape(-1), dtype=np.int64)
    n = route.n_points
    if i.size and (i.min() < 0 or i.max() >= n):
        bad = int(i[np.argmax((i < 0) | (i >= n))])
        raise InputError(f"remaining_energy_batch_j: index {bad} outside the route's 0..{n - 1}")
    v = np.ascontiguousarray(v.reshape(-1))
    m = np.ascontiguousarray(m.reshape(-1))
    check_speed_mps(v, "remaining_energy_batch_j")
    check_mass_kg(m, "remaining_energy_batch_j")
    return i, v, m


def remaining_energy_batch_j(route: Route, index, speed_mps, mass_kg,
                             params: BusParams = BusParams()) -> np.ndarray:
    r"""E_remaining (13) of many bus states on one route [J], each with its own profile.

    Parameters
    ----------
    route : the route all states are on.
    index : int or (k,) ints, matched points I, 0 <= I < N.
    speed_mps : float or (k,), measured speeds v_v [m/s], in [0, :data:`ecp.energy.MAX_SPEED_MPS`].
    mass_kg : float or (k,), vehicle masses [kg], in (0, :data:`ecp.energy.MAX_MASS_KG`].
    params : the vehicle model and prediction limits.

    The three broadcast to one shape (k,); a bad value raises a one-line InputError.

    Returns
    -------
    numpy.ndarray (k,) [J]: element s equals
    ``remaining_energy_j(predict_velocity(route, index[s], speed_mps[s], params), mass_kg[s],
    params)`` to rounding (tests: 1e-9 of the per-point loop of :mod:`ecp.reference`).

    Notes
    -----
    With a :class:`ecp.loss.LossMap` the states are evaluated by compiled kernels: per
    distinct mass one pass of the state-free suffix sums, per state its head up to the point
    where the profile merges with the state-free one. Any other loss callable falls back to
    one :func:`ecp.velocity.predict_velocity` per state.
    """
    i, v, m = _states(route, index, speed_mps, mass_kg)
    out = np.empty(i.size)
    if not isinstance(params.loss, LossMap):
        for s in range(i.size):
            prof = predict_velocity(route, int(i[s]), float(v[s]), params)
            out[s] = remaining_energy_j(prof, float(m[s]), params)
        return out
    t = prediction_tables(route, params)
    free = _free_profile(route, params)
    loss = (params.loss._cells,) + params.loss._grid_consts
    masses, group = np.unique(m, return_inverse=True)
    order = np.argsort(group.reshape(-1), kind="stable")
    bounds = np.searchsorted(group.reshape(-1)[order], np.arange(masses.size + 1))
    for g, mass in enumerate(masses):
        sel = order[bounds[g]:bounds[g + 1]]
        suffix, roll = _kernels.free_suffix(*free.kinematics, float(mass),
                                            params.effective_mass_factor,
                                            params.aero_coef_kg_per_m, params.rolling_coef,
                                            GRAVITY_MPS2, params.aux_power_w, *loss)
        out[sel] = _kernels.remaining_energy_states(
            t.d_m, t.seg_len_m, t.q_m2ps2, t.backward_m2ps2, t.forward_m2ps2, free.triangle_s,
            roll, suffix, free.suffix_time_s, t.accel2_mps2, i[sel], v[sel],
            params.effective_mass_factor * float(mass), params.aero_coef_kg_per_m,
            params.aux_power_w, *loss)
    return out

