"""The 288 kWh traction battery of the true vehicle: OCV, resistance, current, SOC, charging.

Equivalent circuit: an open-circuit voltage source ``U_ocv(soc)`` behind an internal
resistance ``R(soc, T)``. For a terminal power ``P`` (positive = discharge) the current solves

.. math:: P = (U_{ocv} - R I) I

whose physical root (the one that tends to ``P / U_ocv`` as ``R -> 0``) is
``I = 2 P / (U_ocv + sqrt(U_ocv^2 - 4 R P))``. Above ``U_ocv^2 / (4 R)`` no current can deliver
``P``; the power is clipped to the deliverable maximum and flagged, never NaN.

SOC follows coulomb counting, ``d soc = -I dt / Q``. Each step evaluates OCV and resistance at
the step's mid-point SOC (predictor-corrector), so that the chemical energy
``Q * n_s * integral(U_ocv_cell d soc)`` matches ``sum(U I dt + R I^2 dt)`` to second order.

OCV curve (default): a representative NMC cell curve (3.30 V empty, 3.75 V at 50 %, 4.18 V
full; the typical shape of NMC/graphite cells in data sheets and textbooks, e.g. Plett,
*Battery Management Systems* vol. 1) times 180 cells in series: a 594-752 V pack. The
capacity in ampere-hours follows from the nominal 288 kWh and that curve (about 424 Ah). It
is not a measured curve of the paper's bus (none is published).

Resistance (default): 75 mOhm for the pack at 25 C and mid SOC (a 180s pack of large
automotive cells at ~1 mOhm per 144 Ah-class cell, 3p: 180 * 1.25 mOhm / 3), rising by up to
50 % towards empty SOC and by ``exp(0.025 (25 - T))`` at lower temperature (roughly doubles
every 28 K of cooling, Arrhenius-like). The pack temperature is a scenario parameter; there is
no thermal model.

Charge acceptance: ``max_charge_power_w`` (1C = 288 kW) in the constant-current phase,
tapering linearly to zero between ``cv_start_soc`` (0.8) and full: the constant-voltage
phase seen at the terminals. The same limit bounds regeneration; what the battery refuses the
friction brakes take.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecp.errors import InputError

from ._validate import check_number

_NMC_SOC = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
_NMC_CELL_V = (3.30, 3.48, 3.56, 3.62, 3.66, 3.70, 3.75, 3.82, 3.90, 3.98, 4.07, 4.18)


@dataclass(frozen=True, eq=False)
class BatteryParams:
    """Parameters of the traction battery (one pack type for the fleet).

    Parameters
    ----------
    nominal_energy_j : energy between empty and full at open-circuit voltage [J] (288 kWh).
    series_cells : cells in series [-].
    ocv_soc : SOC grid of the OCV curve [-], strictly increasing from 0 to 1.
    ocv_cell_v : cell open-circuit voltage at ``ocv_soc`` [V], increasing.
    resistance_ohm : pack resistance at 25 C and SOC >= ``low_soc_threshold`` [Ohm].
    low_soc_resistance_gain : extra relative resistance at SOC 0 [-], linear up from the threshold.
    low_soc_threshold : SOC below which resistance rises [-].
    resistance_temp_coef_per_k : ``R(T) = R(25 C) exp(k (25 - T))`` [1/K].
    temperature_c : pack temperature [degC] (scenario parameter).
    max_discharge_power_w : BMS discharge power limit [W].
    max_charge_power_w : BMS charge power limit in the CC phase [W] (also bounds regeneration).
    cv_start_soc : SOC above which charge acceptance tapers linearly to zero at full [-].
    """

    nominal_energy_j: float = 288e3 * 3600.0
    series_cells: int = 180
    ocv_soc: tuple[float, ...] = _NMC_SOC
    ocv_cell_v: tuple[float, ...] = _NMC_CELL_V
    resistance_ohm: float = 0.075
    low_soc_resistance_gain: float = 0.5
    low_soc_threshold: float = 0.2
    resistance_temp_coef_per_k: float = 0.025
    temperature_c: float = 25.0
    max_discharge_power_w: float = 500e3
    max_charge_power_w: float = 288e3
    cv_start_soc: float = 0.8
    capacity_as: float = field(init=False)
    _cum_energy_per_soc_v: np.ndarray = field(init=False, repr=False)
    _curve: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        o = "BatteryParams"
        check_number(o, "nominal_energy_j", self.nominal_energy_j, low=0, low_open=True)
        if not isinstance(self.series_cells, int) or isinstance(self.series_cells, bool) \
                or self.series_cells < 1:
            raise InputError(f"{o}.series_cells: must be an integer >= 1, got {self.series_cells!r}")
        check_number(o, "resistance_ohm", self.resistance_ohm, low=0)
        check_number(o, "low_soc_resistance_gain", self.low_soc_resistance_gain, low=0)
        check_number(o, "low_soc_threshold", self.low_soc_threshold, low=0, high=1, low_open=True)
        check_number(o, "resistance_temp_coef_per_k", self.resistance_temp_coef_per_k, low=0)
        check_number(o, "temperature_c", self.temperature_c, low=-40, high=70)
        check_number(o, "max_discharge_power_w", self.max_discharge_power_w, low=0, low_open=True)
        check_number(o, "max_charge_power_w", self.max_charge_power_w, low=0, low_open=True)
        check_number(o, "cv_start_soc", self.cv_start_soc, low=0, high=1, high_open=True)
        soc = np.asarray(self.ocv_soc, dtype=float)
        volts = np.asarray(self.ocv_cell_v, dtype=float)
        if soc.ndim != 1 or soc.size < 2 or soc.shape != volts.shape:
            raise InputError(f"{o}.ocv_soc/ocv_cell_v: need two 1-D sequences of equal length >= 2")
        if not (np.all(np.isfinite(soc)) and np.all(np.isfinite(volts))):
            raise InputError(f"{o}.ocv_soc/ocv_cell_v: contain NaN or infinite values")
        if soc[0] != 0.0 or soc[-1] != 1.0 or np.any(np.diff(soc) <= 0):
            raise InputError(f"{o}.ocv_soc: must increase strictly from 0 to 1")
        if np.any(volts <= 0) or np.any(np.diff(volts) < 0):
            raise InputError(f"{o}.ocv_cell_v: must be positive and non-decreasing")
        # Cumulative integral of the cell OCV over SOC at the grid points [V].
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (volts[1:] + volts[:-1]) * np.diff(soc))])
        cum.setflags(write=False)
        object.__setattr__(self, "_cum_energy_per_soc_v", cum)
        object.__setattr__(self, "capacity_as",
                           float(self.nominal_energy_j / (self.series_cells * cum[-1])))
        # per-step path: the OCV grid as arrays (np.interp would convert the tuples on every
        # call) and the temperature factor of the resistance, which is a constant of the pack
        soc.setflags(write=False)
        volts.setflags(write=False)
        r_temp = self.resistance_ohm * np.exp(self.resistance_temp_coef_per_k
                                              * (25.0 - self.temperature_c))
        object.__setattr__(self, "_curve", (soc, volts, r_temp))

    # --- curves -------------------------------------------------------------------------
    def ocv_v(self, soc) -> np.ndarray:
        """Pack open-circuit voltage [V] at ``soc`` [-] (piecewise linear in SOC)."""
        grid, volts, _ = self._curve
        return self.series_cells * np.interp(soc, grid, volts)

    def resistance(self, soc) -> np.ndarray:
        """Pack internal resistance [Ohm] at ``soc`` [-] and the pack temperature."""
        s = np.asarray(soc, dtype=float)
        low = np.minimum(np.maximum((self.low_soc_threshold - s) / self.low_soc_threshold, 0.0), 1.0)
        return self._curve[2] * (1.0 + self.low_soc_resistance_gain * low)

    def stored_energy_j(self, soc) -> np.ndarray:
        """Chemical energy above empty, ``Q n_s integral_0^soc U_ocv,cell`` [J]."""
        s = np.clip(np.asarray(soc, dtype=float), 0.0, 1.0)
        grid = np.asarray(self.ocv_soc)
        k = np.clip(np.searchsorted(grid, s, side="right") - 1, 0, grid.size - 2)
        v0 = np.interp(grid[k], self.ocv_soc, self.ocv_cell_v)
        v1 = np.interp(s, self.ocv_soc, self.ocv_cell_v)
        partial = 0.5 * (v0 + v1) * (s - grid[k])
        return self.capacity_as * self.series_cells * (self._cum_energy_per_soc_v[k] + partial)

    def charge_limit_w(self, soc) -> np.ndarray:
        """Largest charging power the battery accepts at its terminals [W], >= 0 (CC-CV taper)."""
        s = np.asarray(soc, dtype=float)
        taper = np.minimum(np.maximum((1.0 - s) / (1.0 - self.cv_start_soc), 0.0), 1.0)
        return self.max_charge_power_w * taper


def current_from_power(power_w, ocv_v, resistance_ohm) -> np.ndarray:
    """Physical root of ``P = (U_ocv - R I) I`` [A]; requires ``P <= U_ocv^2 / (4 R)``.

    Written as ``2 P / (U + sqrt(U^2 - 4 R P))`` so that it stays exact for ``R -> 0``.
    """
    p = np.asarray(power_w, dtype=float)
    u = np.asarray(ocv_v, dtype=float)
    disc = np.maximum(u * u - 4.0 * resistance_ohm * p, 0.0)
    return 2.0 * p / (u + np.sqrt(disc))


@dataclass(frozen=True)
class BatteryStep:
    """Result of one battery step, arrays over buses (SI units).

    Attributes
    ----------
    soc : SOC after the step [-], in [0, 1].
    current_a : terminal current [A], positive when discharging.
    terminal_voltage_v : terminal voltage ``U_ocv - R I`` [V].
    ocv_v : open-circuit voltage used in the step (mid-step SOC) [V].
    power_w : terminal power actually exchanged, ``U I`` [W] (may differ from the request).
    internal_loss_w : ``R I^2`` [W].
    power_limited : True where the requested power could not be delivered or accepted.
    """

    soc: np.ndarray
    current_a: np.ndarray
    terminal_voltage_v: np.ndarray
    ocv_v: np.ndarray
    power_w: np.ndarray
    internal_loss_w: np.ndarray
    power_limited: np.ndarray


def _limit_power(params: BatteryParams, soc, ocv, res, power):
    deliverable = np.minimum(params.max_discharge_power_w,
                             np.where(res > 0, ocv * ocv / (4.0 * np.maximum(res, 1e-300)), np.inf))
    # Eps: never sit exactly at the discriminant's zero, where rounding could flip its sign.
    deliverable = deliverable * (1.0 - 1e-12)
    accept = params.charge_limit_w(soc)
    return np.minimum(np.maximum(power, -accept), deliverable)  # np.clip, without its wrapper


def battery_step(params: BatteryParams, soc, power_w, dt_s: float) -> BatteryStep:
    """Apply a terminal power for ``dt_s`` seconds to packs at ``soc`` (vectorised over buses).

    Parameters
    ----------
    params : the pack.
    soc : array (n,), SOC before the step [-], in [0, 1].
    power_w : array (n,), requested terminal power [W]; positive discharges, negative charges
        (regeneration or a charger).
    dt_s : step length [s], > 0.

    Returns
    -------
    BatteryStep ; ``power_limited`` marks where the BMS limits, the OCV-resistance maximum, or
    an empty/full pack changed the power.
    """
    check_number("battery_step", "dt_s", dt_s, low=0, low_open=True)
    s0 = np.asarray(soc, dtype=float)
    p_req = np.asarray(power_w, dtype=float)
    if not np.isfinite(p_req).all():
        raise InputError("battery_step.power_w: contains NaN or infinite values")
    if not (s0.min(initial=0.0) >= 0.0 and s0.max(initial=1.0) <= 1.0):  # NaN fails too
        raise InputError("battery_step.soc: must be finite and in [0, 1]")
    q = params.capacity_as
    # Predictor at the start SOC, corrector at the mid-step SOC.
    ocv0, r0 = params.ocv_v(s0), params.resistance(s0)
    i0 = current_from_power(_limit_power(params, s0, ocv0, r0, p_req), ocv0, r0)
    s_mid = np.minimum(np.maximum(s0 - 0.5 * i0 * dt_s / q, 0.0), 1.0)
    ocv, res = params.ocv_v(s_mid), params.resistance(s_mid)
    p = _limit_power(params, s_mid, ocv, res, p_req)
    current = current_from_power(p, ocv, res)
    # An empty or full pack: the current that lands exactly on the bound.
    current = np.minimum(np.maximum(current, (s0 - 1.0) * q / dt_s), s0 * q / dt_s)
    s1 = np.minimum(np.maximum(s0 - current * dt_s / q, 0.0), 1.0)
    u = ocv - res * current
    p_out = u * current
    # np.isclose(p_out, p_req, rtol=1e-9, atol=1e-6) for finite values, without its overhead
    limited = np.abs(p_out - p_req) > 1e-6 + 1e-9 * np.abs(p_req)
    return BatteryStep(soc=s1, current_a=current, terminal_voltage_v=u, ocv_v=ocv,
                       power_w=p_out, internal_loss_w=res * current * current,
                       power_limited=limited)


def charge_step(params: BatteryParams, soc, charger_power_w, dt_s: float) -> BatteryStep:
    """Apply a charger's power at the terminals for ``dt_s`` [s] (CC-CV taper above
    ``cv_start_soc``); ``charger_power_w`` [W] is >= 0 and is what the charger offers.

    The returned ``power_w`` is negative (energy into the pack); its magnitude is the power
    actually accepted, ``min(offered, charge_limit_w(soc))``.
    """
    offered = np.asarray(charger_power_w, dtype=float)
    if not np.all(np.isfinite(offered)) or np.any(offered < 0):
        raise InputError("charge_step.charger_power_w: must be finite and >= 0")
    return battery_step(params, soc, -offered, dt_s)
