"""Longitudinal dynamics and the remaining energy of a predicted profile (eqs. 9-13)."""
from __future__ import annotations

import numpy as np

from . import _kernels
from .errors import InputError
from .loss import LossMap
from .params import GRAVITY_MPS2, BusParams

#: fastest speed accepted as an input [m/s] (216 km/h, far above any bus): beyond it a speed
#: is a unit or sensor error, and eq. (12)'s loss map would be read far outside its grid
MAX_SPEED_MPS = 60.0
#: heaviest vehicle mass accepted [kg] (100 t; a loaded 18 m articulated bus is about 30 t)
MAX_MASS_KG = 1e5


def check_mass_kg(mass_kg, where: str) -> None:
    """Raise a one-line InputError unless every mass is finite and in (0, MAX_MASS_KG] [kg]."""
    if isinstance(mass_kg, (float, int)) and 0.0 < mass_kg <= MAX_MASS_KG:  # NaN fails
        return
    m = np.asarray(mass_kg, dtype=float)
    if not np.all((m > 0.0) & (m <= MAX_MASS_KG)):  # NaN fails both comparisons
        bad = m.flat[int(np.argmin((m > 0.0) & (m <= MAX_MASS_KG)))] if m.size else m
        raise InputError(f"{where}: mass_kg must be finite and in (0, {MAX_MASS_KG:g}] kg, got {float(bad)!r}")


def check_speed_mps(speed_mps, where: str) -> None:
    """Raise a one-line InputError unless every speed is finite and in [0, MAX_SPEED_MPS] [m/s]."""
    v = np.ascontiguousarray(speed_mps, dtype=float).reshape(-1)
    bad = _kernels.first_outside(v, 0.0, MAX_SPEED_MPS)
    if bad >= 0:
        raise InputError(f"{where}: speed_mps must be finite and in [0, {MAX_SPEED_MPS:g}] m/s, "
                         f"got {float(v[bad])!r}")


def segment_kinematics(distance_m, speed_mps, accel_limit_mps2: float, decel_limit_mps2: float):
    r"""Per-segment speed, acceleration and duration of a profile given at route points.

    Parameters
    ----------
    distance_m : array (n,), cumulative distance of the points [m], strictly increasing.
    speed_mps : array (n,), speed at the points [m/s], >= 0.
    accel_limit_mps2, decel_limit_mps2 : limits used for segments that start and end at rest.

    Returns
    -------
    (speed_mps, accel_mps2, duration_s) : three arrays (n-1,) for the segments.

    Notes
    -----
    Eqs. (8)-(10) with constant acceleration on a segment:

    .. math:: \Delta t_i = \frac{2 (d_{i+1} - d_i)}{v_i + v_{i+1}}, \quad
              v_{s,i} = \tfrac12 (v_i + v_{i+1}), \quad
              a_{s,i} = \frac{v_{i+1} - v_i}{\Delta t_i}

    A segment that this would have the bus crawl along, slower than accelerating and then
    braking within the limits would cover it, is driven as that accel-decel triangle
    instead, :math:`\Delta t = \min(2\Delta d/(v_i + v_{i+1}),\; \sqrt{2\Delta d (1/a_{acc}
    + 1/|a_{dec}|)})`, with mean speed :math:`\Delta d / \Delta t`. This covers both ends at
    rest (two stops in a row, a bus standing just before a stop), where eq. (8) has no finite
    value, and a bus creeping at a few cm/s, where it would predict minutes for a few metres.
    On a uniform grid it only ever applies at the measured point; a short segment followed by
    a long one into a stop can trigger it elsewhere.
    """
    d = np.asarray(distance_m, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    dd = np.diff(d)
    dt = np.minimum(2.0 * dd / np.maximum(v[:-1] + v[1:], _TINY_MPS),
                    triangle_time_s(dd, accel_limit_mps2, decel_limit_mps2))
    return dd / dt, np.diff(v) / dt, dt


def triangle_time_s(length_m, accel_limit_mps2: float, decel_limit_mps2: float):
    """Time to cover a length from rest to rest at the acceleration limits [s]."""
    return np.sqrt(2.0 * np.asarray(length_m, float) * (1.0 / accel_limit_mps2
                                                         - 1.0 / decel_limit_mps2))


#: Floor of v_i + v_i+1 so that eq. (8) gives a huge time instead of a division by zero.
_TINY_MPS = 1e-12


def wheel_force_n(accel_mps2, speed_mps, mass_kg, params: BusParams, grade=None) -> np.ndarray:
    r"""Mean driving force at the wheels [N], eq. (11), with an optional road-grade term.

    .. math:: F = m_{eff} a + c_r m g \cos\theta + c_a v^2 + m g \sin\theta,
              \quad \tan\theta = \text{grade}

    Without grade this is eq. (11) exactly (the paper's route is flat).
    """
    a = np.asarray(accel_mps2, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    force = (params.effective_mass_factor * mass_kg * a
             + params.aero_coef_kg_per_m * v * v)
    if grade is None:
        return force + params.rolling_coef * mass_kg * GRAVITY_MPS2
    g = np.asarray(grade, dtype=float)
    inv = 1.0 / np.sqrt(1.0 + g * g)
    return force + mass_kg * GRAVITY_MPS2 * (params.rolling_coef + g) * inv


def inverter_power_w(speed_mps, force_n, params: BusParams) -> np.ndarray:
    """Electric power at the traction inverter plus auxiliaries [W], eq. (12).

    .. math:: P_{inv} = F v + P_{loss}(v, F) + P_{aux}
    """
    v = np.asarray(speed_mps, dtype=float)
    f = np.asarray(force_n, dtype=float)
    return f * v + params.loss(v, f) + params.aux_power_w


def segment_energy_j(distance_m, speed_mps, mass_kg: float, params: BusParams,
                     segment_grade=None) -> np.ndarray:
    """Energy of each segment of a profile [J]: P_inv,i (t_{i+1} - t_i), the terms of eq. (13).

    Parameters
    ----------
    distance_m, speed_mps : arrays (n,) at the profile's points.
    mass_kg : vehicle mass [kg].
    segment_grade : optional array (n-1,) of segment grades [-].

    Raises InputError for a mass outside (0, :data:`MAX_MASS_KG`] or a speed outside
    [0, :data:`MAX_SPEED_MPS`] (NaN included): such inputs give energies without meaning.
    """
    check_mass_kg(mass_kg, "segment_energy_j")
    check_speed_mps(speed_mps, "segment_energy_j")
    if isinstance(params.loss, LossMap):
        return _segment_energy_compiled(distance_m, speed_mps, float(mass_kg), params,
                                        segment_grade)
    return segment_energy_numpy_j(distance_m, speed_mps, mass_kg, params, segment_grade)


def segment_energy_numpy_j(distance_m, speed_mps, mass_kg: float, params: BusParams,
                           segment_grade=None) -> np.ndarray:
    """:func:`segment_energy_j` by whole-array numpy calls [J], for any loss callable.

    The statement of eqs. (9)-(12) that :func:`ecp._kernels.segment_energies` follows
    operation by operation (tests hold the two bit-equal). No input checks.
    """
    v_seg, accel, dt = segment_kinematics(distance_m, speed_mps, params.accel_limit_mps2,
                                          params.decel_limit_mps2)
    force = wheel_force_n(accel, v_seg, mass_kg, params, segment_grade)
    return inverter_power_w(v_seg, force, params) * dt


def _segment_energy_compiled(distance_m, speed_mps, mass_kg: float, params: BusParams,
                             segment_grade) -> np.ndarray:
    """Per-segment energies [J] in one compiled pass (params.loss is a LossMap)."""
    d = np.ascontiguousarray(distance_m, dtype=float)
    v = np.ascontiguousarray(speed_mps, dtype=float)
    if d.shape != v.shape or d.ndim != 1:
        raise InputError(f"segment_energy_j: distance_m and speed_mps must be 1-D of equal "
                         f"length, got {d.shape} and {v.shape}")
    if d.size < 2:
        return np.empty(0)
    g = _NO_GRADE if segment_grade is None else _segment_grade(segment_grade, d.size - 1)
    loss = params.loss
    return _kernels.segment_energies(d, v, g, mass_kg, params.effective_mass_factor,
                                     params.aero_coef_kg_per_m, params.rolling_coef,
                                     GRAVITY_MPS2, params.aux_power_w, params.accel_limit_mps2,
                                     params.decel_limit_mps2, loss._cells, *loss._grid_consts)


_NO_GRADE = np.empty(0)


def _segment_grade(segment_grade, n_segments: int) -> np.ndarray:
    """The grades as a contiguous (n_segments,) array; a scalar applies to every segment."""
    g = np.asarray(segment_grade, dtype=float)
    if g.ndim == 0:
        return np.full(n_segments, float(g))
    if g.shape != (n_segments,):
        raise InputError(f"segment_energy_j: segment_grade must have {n_segments} values "
                         f"(one per segment), got shape {g.shape}")
    return np.ascontiguousarray(g)


def remaining_energy_j(profile, mass_kg: float, params: BusParams = BusParams()) -> float:
    r"""Predicted energy to drive the rest of the route [J], eq. (13).

    Parameters
    ----------
    profile : a :class:`ecp.velocity.VelocityProfile` (distance_m, speed_mps, segment_grade).
    mass_kg : vehicle mass m [kg] (the processed ECAS weight).
    params : the vehicle model.

    Notes
    -----
    .. math:: E_{remaining} = \sum_{i=I}^{N-1} P_{inv,i} (\tilde t_{i+1} - \tilde t_i)

    A mass outside (0, :data:`MAX_MASS_KG`] or a speed outside [0, :data:`MAX_SPEED_MPS`]
    raises InputError.
    """
    check_mass_kg(mass_kg, "remaining_energy_j")
    check_speed_mps(profile.speed_mps, "remaining_energy_j")
    if profile.speed_mps.size < 2:
        return 0.0
    if isinstance(params.loss, LossMap):
        e = _segment_energy_compiled(profile.distance_m, profile.speed_mps, float(mass_kg),
                                     params, profile.segment_grade)
    else:
        e = segment_energy_numpy_j(profile.distance_m, profile.speed_mps, mass_kg, params,
                                   profile.segment_grade)
    return float(np.sum(e))
