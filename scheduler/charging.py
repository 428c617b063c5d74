"""CC-CV charging physics in closed form (vectorised).

Below the charger's ``cv_threshold_soc`` s_th the battery receives constant power P*eta
(d soc/dt = k = P*eta/C). Above it the power tapers linearly to zero at soc 1:
d soc/dt = k (1 - soc) / (1 - s_th), so soc(t) = 1 - (1 - s_th) exp(-k t / (1 - s_th)).
"""

from __future__ import annotations

import numpy as np

from scheduler.model import Charger


def soc_after(soc0, duration_s, charger: Charger, capacity_j: float, target_soc=1.0) -> np.ndarray:
    """SOC after charging ``duration_s`` seconds from ``soc0``, never above ``target_soc``.

    Parameters
    ----------
    soc0, duration_s, target_soc : array_like
        Start SOC [-], charging time [s] (negative treated as 0), stop SOC [-].
    charger : Charger
    capacity_j : float
        Pack capacity [J].
    """
    soc0 = np.asarray(soc0, dtype=float)
    dt = np.maximum(np.asarray(duration_s, dtype=float), 0.0)
    k = charger.power_w * charger.efficiency / capacity_j
    s_th = charger.cv_threshold_soc
    t_cc = np.maximum(s_th - soc0, 0.0) / k
    cc_soc = soc0 + k * np.minimum(dt, t_cc)
    s_start_cv = np.maximum(cc_soc, np.minimum(soc0, 1.0))
    t_cv = np.maximum(dt - t_cc, 0.0)
    cv_soc = 1.0 - (1.0 - s_start_cv) * np.exp(-k * t_cv / (1.0 - s_th))
    out = np.where(dt <= t_cc, cc_soc, np.maximum(cv_soc, cc_soc))
    return np.minimum(out, np.maximum(np.asarray(target_soc, dtype=float), soc0))


def time_to_soc(soc0, target_soc, charger: Charger, capacity_j: float) -> np.ndarray:
    """Seconds needed to charge from ``soc0`` to ``target_soc`` (0 if already there; inf if >= 1)."""
    soc0 = np.asarray(soc0, dtype=float)
    tgt = np.asarray(target_soc, dtype=float)
    k = charger.power_w * charger.efficiency / capacity_j
    s_th = charger.cv_threshold_soc
    lo = np.minimum(soc0, tgt)
    t_cc = (np.clip(tgt, None, s_th) - np.clip(lo, None, s_th)).clip(min=0.0) / k
    a = np.maximum(lo, s_th)
    b = np.maximum(tgt, s_th)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_cv = np.where(b > a, (1.0 - s_th) / k * np.log((1.0 - a) / (1.0 - b)), 0.0)
    return np.where(tgt <= soc0, 0.0, t_cc + t_cv)
