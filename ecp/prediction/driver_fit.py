r"""The bus's own acceleration limits, fitted from its recorded driving (issue 11, item 8).

The paper's Table I gives :math:`a_{x,acc} = 0.9` and :math:`a_{x,dec} = -0.8` m/s^2, "based on
previously measured velocity profiles of the same vehicle" (section III-A); the paper does not
say how. Here the fit is the plainest reading of that sentence: over the recorded speed traces,
the mean acceleration of the samples inside phases where the bus clearly accelerates, and the
mean of those inside phases where it clearly brakes.

Pure: numpy over arrays an operator records (time and speed per sample); no SUMO, no plant.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from ecp.errors import InputError
from ecp.params import BusParams

#: |acceleration| below this is cruising, coasting or noise, not a driver's accelerating or
#: braking phase [m/s^2]
PHASE_THRESHOLD_MPS2 = 0.3
#: samples where the bus is slower than this on both sides are standing or creeping [m/s]
MIN_SPEED_MPS = 1.0
#: fewer samples of a phase than this keep the Table I value of that limit
MIN_PHASE_SAMPLES = 30


@dataclass(frozen=True)
class DriverLimits:
    """Acceleration limits fitted from recorded driving, with what they rest on.

    Parameters
    ----------
    accel_limit_mps2 : fitted :math:`a_{x,acc}` [m/s^2], > 0.
    decel_limit_mps2 : fitted :math:`a_{x,dec}` [m/s^2], < 0.
    n_accel_samples, n_decel_samples : samples of each phase the fit used [-]; 0 where too
        few (below :data:`MIN_PHASE_SAMPLES`) were found and the Table I value was kept.
    """

    accel_limit_mps2: float
    decel_limit_mps2: float
    n_accel_samples: int = 0
    n_decel_samples: int = 0

    def __post_init__(self) -> None:
        for name, ok, rule in (("accel_limit_mps2", lambda x: x > 0, "> 0"),
                               ("decel_limit_mps2", lambda x: x < 0, "< 0")):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
                raise InputError(f"DriverLimits.{name}: must be finite and {rule}, got {value!r}")
        for name in ("n_accel_samples", "n_decel_samples"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 0:
                raise InputError(f"DriverLimits.{name}: must be an integer >= 0, got {value!r}")


def phase_accelerations_mps2(time_s, speed_mps, threshold_mps2: float = PHASE_THRESHOLD_MPS2,
                             min_speed_mps: float = MIN_SPEED_MPS) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations inside the accelerating and inside the braking phases of one speed trace.

    Parameters
    ----------
    time_s : 1-D array, sample times [s], strictly increasing.
    speed_mps : 1-D array of the same length, measured speed [m/s], finite and >= 0.
    threshold_mps2 : a sample is inside an accelerating phase where the speed change to both
        neighbours exceeds this rate, inside a braking phase where both are below minus it
        [m/s^2], > 0.
    min_speed_mps : a sample is kept where either neighbour is at least this fast [m/s].

    Returns
    -------
    (accelerating, braking): the central differences
    :math:`(v_{i+1} - v_{i-1}) / (t_{i+1} - t_{i-1})` [m/s^2] at the kept interior samples of
    each phase. Requiring both one-sided differences leaves out the samples where a phase
    begins or ends, whose central difference mixes it with cruising.
    """
    t = np.asarray(time_s, float)
    v = np.asarray(speed_mps, float)
    if t.ndim != 1 or v.shape != t.shape:
        raise InputError(f"phase_accelerations_mps2: time_s and speed_mps must be 1-D of one "
                         f"length, got {t.shape} and {v.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v)) and np.all(v >= 0)):
        raise InputError("phase_accelerations_mps2: time_s and speed_mps must be finite, "
                         "speed_mps >= 0")
    if np.any(np.diff(t) <= 0):
        raise InputError("phase_accelerations_mps2: time_s must be strictly increasing")
    if not (isinstance(threshold_mps2, (int, float)) and math.isfinite(threshold_mps2)
            and threshold_mps2 > 0):
        raise InputError(f"phase_accelerations_mps2.threshold_mps2: must be finite and > 0, "
                         f"got {threshold_mps2!r}")
    if t.size < 3:
        return np.empty(0), np.empty(0)
    one_sided = np.diff(v) / np.diff(t)
    back, fwd = one_sided[:-1], one_sided[1:]
    central = (v[2:] - v[:-2]) / (t[2:] - t[:-2])
    moving = np.maximum(v[2:], v[:-2]) >= min_speed_mps
    up = moving & (back > threshold_mps2) & (fwd > threshold_mps2)
    down = moving & (back < -threshold_mps2) & (fwd < -threshold_mps2)
    return central[up], central[down]


def fit_driver_limits(traces: Iterable[tuple[Sequence[float], Sequence[float]]],
                      default: BusParams = BusParams(), *,
                      threshold_mps2: float = PHASE_THRESHOLD_MPS2,
                      min_samples: int = MIN_PHASE_SAMPLES) -> DriverLimits:
    r"""Fit :math:`a_{x,acc}` and :math:`a_{x,dec}` to recorded speed traces.

    Parameters
    ----------
    traces : (time [s], speed [m/s]) arrays per recorded trip.
    default : where a phase has fewer than ``min_samples`` samples its limit is the one of
        ``default`` (Table I unless given).
    threshold_mps2 : phase threshold of :func:`phase_accelerations_mps2` [m/s^2], > 0.
    min_samples : fewest samples of a phase the fit trusts [-], >= 1.

    Returns
    -------
    DriverLimits: the mean acceleration of the samples inside accelerating phases and the
    mean of those inside braking phases, over all traces together.

    Notes
    -----
    The mean, not a high quantile: the predicted profile accelerates and brakes at exactly the
    limit, so the limit that reproduces the time spent accelerating and braking (and with it
    the braking power the regeneration limit clips) is the typical value, as Table I's 0.9 /
    -0.8 are typical, not extreme, values of the paper's bus.
    """
    if not (isinstance(min_samples, (int, np.integer)) and min_samples >= 1):
        raise InputError(f"fit_driver_limits.min_samples: must be an integer >= 1, "
                         f"got {min_samples!r}")
    parts = [phase_accelerations_mps2(t, v, threshold_mps2) for t, v in traces]
    if not parts:  # still check the threshold
        parts = [phase_accelerations_mps2([0.0, 1.0, 2.0], [0.0, 0.0, 0.0], threshold_mps2)]
    up = np.concatenate([p[0] for p in parts])
    down = np.concatenate([p[1] for p in parts])
    acc, n_acc = ((float(up.mean()), int(up.size)) if up.size >= min_samples
                  else (float(default.accel_limit_mps2), 0))
    dec, n_dec = ((float(down.mean()), int(down.size)) if down.size >= min_samples
                  else (float(default.decel_limit_mps2), 0))
    return DriverLimits(acc, dec, n_acc, n_dec)
