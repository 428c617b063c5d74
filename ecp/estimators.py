"""On-line estimators of the adaptive prediction mode (:mod:`ecp.adaptive`): recursive least
squares of the rolling resistance and mass scale, forgetting means and histograms, and the
electrical regeneration limit. Plain-float state: each update is a few float operations."""
from __future__ import annotations

import math
from typing import Optional

from .errors import InputError
from .params import GRAVITY_MPS2


def _finite(*xs: float) -> bool:
    for x in xs:
        if not (isinstance(x, (int, float)) and math.isfinite(x)):
            return False
    return True


class ParameterRLS:
    r"""Recursive least squares for the mass scale and rolling resistance, in plain floats.

    Regression (per sample or window, :meth:`update_force`):

    .. math:: F_{meas} - c_a v^2 = k_m\, m_{ecas} (f_m a + g \sin\theta)
              + (k_m c_r)\, m_{ecas}\, g \cos\theta

    with :math:`\theta = [k_m, k_m c_r]`. Both sides are divided by the ECAS weight
    :math:`m_{ecas} g`, so the unknowns and regressors are of order one and the noise is in
    N per N of weight; the estimator is then a Kalman filter for a random-walk parameter
    written as exponentially weighted RLS: ``P`` is the covariance of theta [-], the prior
    is its start, and ``noise_std`` the standard deviation of the normalised residual.

    Parameters
    ----------
    rolling_coef, mass_scale : prior values [-].
    rolling_coef_std, mass_scale_std : prior standard deviations [-]; they are also the
        caps on the standard deviations, so forgetting never winds the covariance up beyond
        the prior while the signal does not excite a direction (cruising only).
    forgetting : factor lambda in (0, 1] per update [-].
    noise_std : standard deviation of the normalised residual [-].
    mass_scale_range, rolling_coef_range : clamps (physical ranges) of the estimates.
    """

    def __init__(self, rolling_coef: float = 0.007, mass_scale: float = 1.0, *,
                 rolling_coef_std: float = 0.0015, mass_scale_std: float = 0.05,
                 forgetting: float = 0.999, noise_std: float = 3e-3,
                 mass_scale_range: tuple[float, float] = (0.8, 1.2),
                 rolling_coef_range: tuple[float, float] = (0.002, 0.02)) -> None:
        o = "ParameterRLS"
        for name, value, ok, rule in (
                ("rolling_coef", rolling_coef, rolling_coef >= 0, ">= 0"),
                ("mass_scale", mass_scale, mass_scale > 0, "> 0"),
                ("rolling_coef_std", rolling_coef_std, rolling_coef_std > 0, "> 0"),
                ("mass_scale_std", mass_scale_std, mass_scale_std > 0, "> 0"),
                ("forgetting", forgetting, 0 < forgetting <= 1, "in (0, 1]"),
                ("noise_std", noise_std, noise_std > 0, "> 0")):
            if not _finite(value) or not ok:
                raise InputError(f"{o}.{name}: must be finite and {rule}, got {value!r}")
        for name, (lo, hi) in (("mass_scale_range", mass_scale_range),
                               ("rolling_coef_range", rolling_coef_range)):
            if not (_finite(lo, hi) and 0 <= lo < hi):
                raise InputError(f"{o}.{name}: must be (low, high) with 0 <= low < high")
        self._km_lo, self._km_hi = float(mass_scale_range[0]), float(mass_scale_range[1])
        self._cr_lo, self._cr_hi = float(rolling_coef_range[0]), float(rolling_coef_range[1])
        k = min(max(float(mass_scale), self._km_lo), self._km_hi)
        c = min(max(float(rolling_coef), self._cr_lo), self._cr_hi)
        self._t1, self._t2 = k, k * c
        # covariance of theta: theta2 = k c, so its prior std is about k * std(c_r)
        self._p11_max = float(mass_scale_std) ** 2
        self._p22_max = (k * float(rolling_coef_std)) ** 2
        self._p11, self._p12, self._p22 = self._p11_max, 0.0, self._p22_max
        self._lam = float(forgetting)
        self._r = float(noise_std) ** 2
        self.n_updates = 0

    # ---------------------------------------------------------------- estimates
    @property
    def mass_scale(self) -> float:
        """Estimated true mass / processed ECAS mass [-]."""
        return self._t1

    @property
    def rolling_coef(self) -> float:
        """Estimated rolling-resistance coefficient c_r [-]."""
        return self._t2 / self._t1

    @property
    def rolling_force_coef(self) -> float:
        """Estimated k_m c_r [-]: rolling force per processed ECAS weight, the product the
        prediction uses and the best-identified combination (cruising alone fixes it)."""
        return self._t2

    @property
    def rolling_force_coef_var(self) -> float:
        """Variance of k_m c_r [-]."""
        return self._p22

    @property
    def mass_scale_var(self) -> float:
        """Variance of the mass scale [-]."""
        return self._p11

    @property
    def rolling_coef_var(self) -> float:
        """Variance of c_r [-], by the delta method on c_r = theta2 / theta1."""
        t1, t2 = self._t1, self._t2
        g1, g2 = -t2 / (t1 * t1), 1.0 / t1
        return g1 * g1 * self._p11 + 2.0 * g1 * g2 * self._p12 + g2 * g2 * self._p22

    # ---------------------------------------------------------------- updates
    def update(self, y: float, phi1: float, phi2: float) -> bool:
        """One RLS step on the normalised regression ``y = phi1 k_m + phi2 k_m c_r``.

        Returns False (and changes nothing) for non-finite input.
        """
        if not (math.isfinite(y) and math.isfinite(phi1) and math.isfinite(phi2)):
            return False
        lam = self._lam
        p11, p12, p22 = self._p11 / lam, self._p12 / lam, self._p22 / lam
        # Cap the variances at the prior (congruence by a diagonal keeps P positive definite).
        if p11 > self._p11_max:
            f = math.sqrt(self._p11_max / p11)
            p11, p12 = self._p11_max, p12 * f
        if p22 > self._p22_max:
            f = math.sqrt(self._p22_max / p22)
            p22, p12 = self._p22_max, p12 * f
        g1 = p11 * phi1 + p12 * phi2
        g2 = p12 * phi1 + p22 * phi2
        den = self._r + phi1 * g1 + phi2 * g2
        if not (den > 0.0 and math.isfinite(den)):
            return False
        e = y - (phi1 * self._t1 + phi2 * self._t2)
        k1, k2 = g1 / den, g2 / den
        t1 = self._t1 + k1 * e
        t2 = self._t2 + k2 * e
        if not (math.isfinite(t1) and math.isfinite(t2) and math.isfinite(k1 * g1 + k2 * g2)):
            return False  # overflow on absurd input: keep the state
        # clamp to the physical ranges: k_m first, then c_r = t2 / t1 within its range
        t1 = min(max(t1, self._km_lo), self._km_hi)
        t2 = min(max(t2, t1 * self._cr_lo), t1 * self._cr_hi)
        self._t1, self._t2 = t1, t2
        # rounding can break positive definiteness for extreme regressors: restore it
        p11, p12, p22 = max(p11 - k1 * g1, 1e-18), p12 - k1 * g2, max(p22 - k2 * g2, 1e-18)
        bound = math.sqrt(p11 * p22)
        self._p11, self._p12, self._p22 = p11, min(max(p12, -bound), bound), p22
        self.n_updates += 1
        return True

    def update_force(self, force_n: float, speed_mps: float, accel_mps2: float,
                     mass_ecas_kg: float, grade: float = 0.0, *,
                     aero_coef_kg_per_m: float = 3.36,
                     effective_mass_factor: float = 1.02) -> bool:
        """One step from a measured wheel force [N] at a speed [m/s], acceleration [m/s^2],
        processed ECAS mass [kg] and road grade [-] (rise/run). False for unusable input."""
        if not _finite(force_n, speed_mps, accel_mps2, mass_ecas_kg, grade) or mass_ecas_kg <= 0:
            return False
        w = mass_ecas_kg * GRAVITY_MPS2
        cos = 1.0 / math.sqrt(1.0 + grade * grade)
        y = (force_n - aero_coef_kg_per_m * speed_mps * speed_mps) / w
        return self.update(y, effective_mass_factor * accel_mps2 / GRAVITY_MPS2 + grade * cos, cos)


class ForgettingMean:
    """Exponentially forgetting weighted mean, O(1) per update.

    ``value = sum(lambda^age w x) / sum(lambda^age w)``, started from a prior of weight
    ``prior_weight``. Non-finite samples or weights <= 0 change nothing.
    """

    def __init__(self, prior: float, prior_weight: float, forgetting: float = 0.999) -> None:
        if not (_finite(prior, prior_weight, forgetting) and prior_weight >= 0
                and 0 < forgetting <= 1):
            raise InputError("ForgettingMean: prior and prior_weight must be finite "
                             "(weight >= 0), forgetting in (0, 1]")
        self._sw = float(prior_weight)
        self._sx = float(prior) * float(prior_weight)
        self._prior = float(prior)
        self._lam = float(forgetting)
        self.evidence = 0.0  #: sum of the data weights, without forgetting

    def add(self, x: float, weight: float = 1.0) -> None:
        if not (math.isfinite(x) and math.isfinite(weight) and weight > 0.0):
            return
        lam = self._lam
        self._sw = lam * self._sw + weight
        self._sx = lam * self._sx + weight * x
        self.evidence += weight

    @property
    def value(self) -> float:
        return self._sx / self._sw if self._sw > 0.0 else self._prior


class ForgettingHistogram:
    """Exponentially forgetting weighted histogram on a fixed grid: O(1) per update, a
    quantile in O(bins) (asked only when re-parameterising).

    Forgetting without touching every bin: each new sample's weight is multiplied by a
    growing factor ``lambda^-n`` instead of shrinking the old ones; all bins are rescaled
    once the factor gets large. Samples outside ``[low, high]`` count in the edge bins.

    Parameters
    ----------
    low, high : range of the grid; bins : number of bins.
    forgetting : lambda in (0, 1] per sample.
    prior, prior_weight : a prior sample and its weight (0: none).
    """

    def __init__(self, low: float, high: float, bins: int, forgetting: float = 0.999,
                 prior: Optional[float] = None, prior_weight: float = 0.0) -> None:
        if not (_finite(low, high, forgetting, prior_weight) and low < high and bins >= 1
                and 0 < forgetting <= 1 and prior_weight >= 0):
            raise InputError("ForgettingHistogram: needs finite low < high, bins >= 1, "
                             "forgetting in (0, 1], prior_weight >= 0")
        self._lo, self._n = float(low), int(bins)
        self._width = (float(high) - float(low)) / self._n
        self._inv = 1.0 / self._width
        self._w = [0.0] * self._n
        self._x = [0.0] * self._n  # weighted sums of the samples per bin
        self._total = 0.0
        self._grow = 1.0
        self._inv_lam = 1.0 / float(forgetting)
        self.evidence = 0.0  #: sum of the data weights, without forgetting
        if prior is not None and prior_weight > 0:
            self._add(float(prior), float(prior_weight))

    def _add(self, x: float, weight: float) -> None:
        k = int((x - self._lo) * self._inv)
        k = 0 if k < 0 else (self._n - 1 if k >= self._n else k)
        w = weight * self._grow
        self._w[k] += w
        self._x[k] += w * x
        self._total += w
        self._grow *= self._inv_lam
        if self._grow > 1e100:
            f = 1.0 / self._grow
            self._w = [b * f for b in self._w]
            self._x = [b * f for b in self._x]
            self._total *= f
            self._grow = 1.0

    def add(self, x: float, weight: float = 1.0) -> None:
        """Add a sample; non-finite samples or weights <= 0 change nothing."""
        if not (math.isfinite(x) and math.isfinite(weight) and weight > 0.0):
            return
        self._add(x, weight)
        self.evidence += weight

    def quantile(self, q: float) -> float:
        """The q-quantile (0..1) to the bin: the weighted mean of the samples in the bin
        that holds it (exact for a point mass, such as a driver's plateau); the grid's
        middle when empty."""
        if not self._total > 0.0:
            return self._lo + 0.5 * self._n * self._width
        target = min(max(q, 0.0), 1.0) * self._total
        acc = 0.0
        for k, b in enumerate(self._w):
            if acc + b >= target and b > 0.0:
                return self._x[k] / b
            acc += b
        return self._lo + self._n * self._width


class RegenLimitEstimator:
    """The largest electrical regeneration power the bus delivers [W].

    A braking window whose measured electrical power is well above (less negative than)
    what the model predicts for the measured deceleration is *saturated*: the inverter
    delivered its limit and the friction brakes took the rest. The estimate is the
    forgetting mean of the regenerated power of saturated windows (each contributing the
    largest of its samples, since a window may start or end unsaturated), but never less
    than the largest regeneration seen unsaturated. Without saturated windows there is no
    evidence of a limit and :attr:`limit_w` is None.

    Parameters
    ----------
    prior_w : a prior limit [W] (e.g. the fleet's), or None.
    margin_w, margin_fraction : a window is saturated when the model's regeneration exceeds
        the measured by more than ``max(margin_w, margin_fraction * measured)``: speed noise
        makes the model's power uncertain by several kW.
    """

    def __init__(self, prior_w: Optional[float] = None, *, margin_w: float = 10e3,
                 margin_fraction: float = 0.15, forgetting: float = 0.99,
                 limit_range_w: tuple[float, float] = (10e3, 500e3)) -> None:
        if prior_w is not None and not (_finite(prior_w) and prior_w > 0):
            raise InputError(f"RegenLimitEstimator.prior_w: must be finite and > 0, got {prior_w!r}")
        self._mean = ForgettingMean(0.0 if prior_w is None else float(prior_w),
                                    0.0 if prior_w is None else 1.0, forgetting)
        self._margin_w, self._margin_frac = float(margin_w), float(margin_fraction)
        self._lo, self._hi = float(limit_range_w[0]), float(limit_range_w[1])
        self._has = prior_w is not None
        self.max_unsaturated_w = 0.0
        self.saturated_windows = 0

    def add_window(self, measured_w: float, peak_regen_w: float, model_w: float) -> None:
        """One braking window: its mean measured power [W] (< 0), the largest regenerated
        power of its samples [W] (> 0) and the model's electrical power [W] without limit."""
        if not _finite(measured_w, peak_regen_w, model_w) or measured_w >= 0.0:
            return
        if model_w < measured_w - max(self._margin_w, -self._margin_frac * measured_w):
            self._mean.add(min(max(peak_regen_w, self._lo), self._hi))
            self._has = True
            self.saturated_windows += 1
        elif -measured_w > self.max_unsaturated_w:
            self.max_unsaturated_w = -measured_w

    @property
    def limit_w(self) -> Optional[float]:
        if not self._has:
            return None
        return min(max(self._mean.value, self.max_unsaturated_w, self._lo), self._hi)
