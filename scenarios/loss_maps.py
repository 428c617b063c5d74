r"""The ECP's loss map for an evaluation: its default synthetic map, or the evaluated truth's
loss map as an operator would measure it on a chassis dynamometer (``--ecp-loss-map``).

The paper's model had its own bus's measured loss map [10]. ``"measured"`` gives the ECP the
same for each truth of ``[plant] model``: the loss ``P_loss(v, F) = P_dc(v, F) - F v`` [W]
at wheel speed ``v`` [m/s] and tractive force ``F`` [N] (the ECP's eq. 12 form,
:class:`ecp.loss.LossMap`), tabulated on the default map's grid:

``testbed``
    :func:`scenarios.plant.powertrain.dyno_loss_w` of the fleet's nominal bus (every range
    at its centre) with the run's brake blending;
``mmpevem``
    SUMO's MMPEVEM (``SimpleEvPowertrain::calcPowerConsumption``) on the vType the testbed
    writes: motor speed ``n = 60 i v / (2 pi r)`` [rpm], torque ``M = F r / i`` divided by
    the gear efficiency when motoring and multiplied by it when recuperating, the
    recuperation torque and power caps (the rest goes to the brakes, so counts as loss), the
    ``powerLossMap`` read as SUMO's ``CharacteristicMap`` reads it, and the battery-current
    term of its ``internalBatteryResistance``;
``sumo_energy``
    SUMO's Energy model (``HelpersEnergy::compute``): the wheel power ``F v`` plus the
    ``constantPowerIntake``, divided by ``propulsionEfficiency`` when positive, multiplied by
    ``recuperationEfficiency`` when negative.

The truths' parameters are read from the vType element the testbed writes into SUMO
(:func:`scenarios.cosim.coupling.bus_vtype_xml`), not from the Python defaults behind it.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ecp.errors import InputError
from ecp.loss import DEFAULT_LOSS_MAP, LossMap
from scenarios.cosim.coupling import bus_vtype_xml
from scenarios.plant import Braking, FleetDistributions, draw_bus
from scenarios.plant.external import PLANT_MODELS
from scenarios.plant.powertrain import dyno_loss_w

#: the values of ``--ecp-loss-map``
ECP_LOSS_MAPS = ("default", "measured")
#: the dynamometer's grid: the default synthetic map's (0..25 m/s, -30..30 kN)
SPEED_GRID_MPS = DEFAULT_LOSS_MAP.speed_grid_mps
FORCE_GRID_N = DEFAULT_LOSS_MAP.force_grid_n


def vtype_params(vtype_xml: str) -> dict[str, str]:
    """The ``<param key=... value=...>`` children of a vType element, as text."""
    root = ET.fromstring(vtype_xml)
    return {p.get("key"): p.get("value") for p in root.iter("param")}


def _number(params: dict[str, str], key: str, default: float | None = None) -> float:
    if key not in params:
        if default is None:
            raise InputError(f"vType: param {key!r} missing (needed for the measured loss map)")
        return default
    return float(params[key])


@dataclass(frozen=True)
class CharacteristicMap:
    """A 2-D table as SUMO's ``CharacteristicMap`` holds it (``powerLossMap``).

    Parameters
    ----------
    axis0, axis1 : the two axes, increasing (MMPEVEM: motor speed [rpm], torque [N m]).
    table : values (len(axis1), len(axis0)), axis0 fastest as in SUMO's flattened string.
    """

    axis0: np.ndarray
    axis1: np.ndarray
    table: np.ndarray

    @classmethod
    def parse(cls, text: str) -> "CharacteristicMap":
        """From SUMO's map string ``2,1|a0,a0,...;a1,a1,...|v,v,...``."""
        dims, axes, values = text.split("|")
        if dims.strip() != "2,1":
            raise InputError(f"powerLossMap: expected a 2-input, 1-output map, got {dims!r}")
        a0, a1 = (np.array([float(x) for x in a.split(",")]) for a in axes.split(";"))
        flat = np.array([float(x) for x in values.split(",")])
        if flat.size != a0.size * a1.size:
            raise InputError(f"powerLossMap: {flat.size} values for a {a0.size} x {a1.size} grid")
        return cls(a0, a1, flat.reshape(a1.size, a0.size))

    def __call__(self, x0, x1) -> np.ndarray:
        r"""SUMO's interpolation (``CharacteristicMap::eval``), vectorised; NaN outside.

        Notes
        -----
        Not bilinear: from the nearest grid point ``(i, j)`` (ties to the lower index) each
        axis adds its own first-order term, the slope towards the side the point lies on
        (backwards at the last grid point):

        .. math:: y = y_{ij} + s_0 \frac{\Delta_0 y}{\Delta_0 x} + s_1 \frac{\Delta_1 y}{\Delta_1 x}
        """
        x0, x1 = np.broadcast_arrays(np.asarray(x0, float), np.asarray(x1, float))
        i, s0, inside0 = _nearest(self.axis0, x0)
        j, s1, inside1 = _nearest(self.axis1, x1)
        y = self.table[j, i]
        i2 = _neighbour(i, s0, self.axis0.size)
        j2 = _neighbour(j, s1, self.axis1.size)
        y = y + s0 * (self.table[j, i2] - y) / (self.axis0[i2] - self.axis0[i])
        y = y + s1 * (self.table[j2, i] - self.table[j, i]) / (self.axis1[j2] - self.axis1[j])
        return np.where(inside0 & inside1, y, np.nan)


def _nearest(axis: np.ndarray, x: np.ndarray):
    """Nearest index on ``axis`` (ties to the lower), offset ``x - axis[i]``, inside flag."""
    k = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, axis.size - 2)
    upper = (x - axis[k]) > (axis[k + 1] - x)
    i = np.where(x >= axis[-1], axis.size - 1, k + upper)
    inside = (x >= axis[0]) & (x <= axis[-1])
    return i, x - axis[i], inside


def _neighbour(i: np.ndarray, s: np.ndarray, n: int) -> np.ndarray:
    """The second support point: below for a negative offset or at the last point."""
    down = ((s < 0) & (i > 0)) | (i == n - 1)
    return np.where(down, i - 1, i + 1)


@dataclass(frozen=True)
class MmpevemDrive:
    """What MMPEVEM's power depends on besides the road loads (vType parameters).

    Parameters
    ----------
    wheel_radius_m : ``wheelRadius`` [m].
    gear_ratio : ``gearRatio``, motor / wheel speed [-].
    gear_efficiency : ``gearEfficiency`` [-].
    max_regen_torque_nm, max_regen_power_w : ``maximumRecuperationTorque`` [N m],
        ``maximumRecuperationPower`` [W].
    battery_resistance_ohm, battery_voltage_v : ``internalBatteryResistance`` [Ohm],
        ``nominalBatteryVoltage`` [V].
    constant_power_w : ``constantPowerIntake`` [W].
    loss_map : ``powerLossMap``, motor + inverter loss [W] over speed [rpm] and torque [N m].
    """

    wheel_radius_m: float
    gear_ratio: float
    gear_efficiency: float
    max_regen_torque_nm: float
    max_regen_power_w: float
    battery_resistance_ohm: float
    battery_voltage_v: float
    constant_power_w: float
    loss_map: CharacteristicMap

    @classmethod
    def from_vtype(cls, params: dict[str, str]) -> "MmpevemDrive":
        """From the vType's params (:func:`vtype_params`); SUMO's defaults where unset."""
        n = lambda key, default=None: _number(params, key, default)  # noqa: E731
        if "powerLossMap" not in params:
            raise InputError("vType: param 'powerLossMap' missing (needed for the measured loss map)")
        return cls(n("wheelRadius"), n("gearRatio"), n("gearEfficiency"),
                   abs(n("maximumRecuperationTorque")), abs(n("maximumRecuperationPower")),
                   n("internalBatteryResistance"), n("nominalBatteryVoltage"),
                   n("constantPowerIntake", 0.0), CharacteristicMap.parse(params["powerLossMap"]))


def mmpevem_dc_power_w(speed_mps, force_n, drive: MmpevemDrive) -> np.ndarray:
    r"""MMPEVEM's battery power [W] at wheel speed [m/s] and tractive force [N].

    Notes
    -----
    .. math::
        n = \frac{60\, i\, v}{2 \pi r}, \quad
        M = \frac{F r}{i} \eta_g^{-\mathrm{sgn} F}, \quad
        P_b = M \omega + P_{loss}(n, M) + P_c, \quad
        P = \frac{2 P_b}{1 + \sqrt{1 - 4 R P_b / U_0^2}}

    with ``M`` capped at ``-M_rec`` and ``M omega`` at ``-P_rec`` when recuperating (the
    last is SUMO's ``U0^2/(2R) - U0 sqrt((U0^2 - 4 R P_b)/(4 R^2))``, written without its
    cancellation). The motoring limits are not applied: beyond them SUMO flags the state
    invalid (the testbed takes 0 W), and the testbed's vType puts them above what the
    driver asks.
    """
    d = drive
    v = np.asarray(speed_mps, float)
    f = np.asarray(force_n, float)
    n_rpm = v / (2.0 * math.pi * d.wheel_radius_m) * 60.0 * d.gear_ratio
    omega = np.maximum(2.0 * math.pi * n_rpm / 60.0, np.finfo(float).eps)
    torque = f * d.wheel_radius_m / d.gear_ratio
    torque = np.where(f < 0, torque * d.gear_efficiency, torque / d.gear_efficiency)
    torque = np.maximum(torque, -d.max_regen_torque_nm)
    torque = np.maximum(torque, -d.max_regen_power_w / omega)
    p_battery = torque * omega + d.loss_map(n_rpm, torque) + d.constant_power_w
    u2 = d.battery_voltage_v ** 2
    return 2.0 * p_battery / (1.0 + np.sqrt(1.0 - 4.0 * d.battery_resistance_ohm * p_battery / u2))


def mmpevem_loss_w(speed_mps, force_n, drive: MmpevemDrive) -> np.ndarray:
    """MMPEVEM's powertrain loss as the ECP reads it, ``P - F v`` [W]."""
    return mmpevem_dc_power_w(speed_mps, force_n, drive) - np.asarray(force_n, float) * speed_mps


@dataclass(frozen=True)
class EnergyModelDrive:
    """What SUMO's Energy model's battery power adds to the wheel power (vType parameters).

    Parameters
    ----------
    propulsion_efficiency : ``propulsionEfficiency`` [-] (SUMO's default 0.9).
    recuperation_efficiency : ``recuperationEfficiency`` [-] (SUMO's default 0.8).
    constant_power_w : ``constantPowerIntake`` [W] (SUMO's default 100 W).
    """

    propulsion_efficiency: float
    recuperation_efficiency: float
    constant_power_w: float

    @classmethod
    def from_vtype(cls, params: dict[str, str]) -> "EnergyModelDrive":
        """From the vType's params; InputError where the loss would not be a map over
        speed and force (a deceleration-dependent recuperation)."""
        if _number(params, "recuperationEfficiencyByDecel", 0.0) != 0.0:
            raise InputError("vType: recuperationEfficiencyByDecel != 0 makes the Energy model's "
                             "loss depend on the deceleration; no (speed, force) map")
        return cls(_number(params, "propulsionEfficiency", 0.9),
                   _number(params, "recuperationEfficiency", 0.8),
                   _number(params, "constantPowerIntake", 100.0))


def energy_model_loss_w(speed_mps, force_n, drive: EnergyModelDrive) -> np.ndarray:
    r"""The Energy model's powertrain loss as the ECP reads it [W].

    Notes
    -----
    With the wheel power ``P = F v + P_c``, the battery power is ``P / eta_p`` for ``P > 0``
    and ``eta_r P`` otherwise, so the loss ``P_bat - F v`` is
    ``(1/eta_p - 1) P + P_c`` when motoring and ``(1 - eta_r) |P| + P_c`` when braking.
    """
    wheel = np.asarray(force_n, float) * np.asarray(speed_mps, float)
    p = wheel + drive.constant_power_w
    battery = np.where(p > 0, p / drive.propulsion_efficiency, p * drive.recuperation_efficiency)
    return battery - wheel


def testbed_loss_w(speed_mps, force_n, fleet: FleetDistributions = FleetDistributions(),
                   braking: Braking = Braking()) -> np.ndarray:
    """The testbed plant's dynamometer loss [W]: :func:`dyno_loss_w` of the fleet's nominal
    bus (its powertrain with every range at its centre) and the run's brake blending."""
    nominal = draw_bus(0, 0, fleet.nominal())
    return dyno_loss_w(speed_mps, force_n, nominal.powertrain, braking)


def measured_loss_map(plant_model: str, fleet: FleetDistributions = FleetDistributions(),
                      braking: Braking = Braking()) -> LossMap:
    """The truth's loss map on the dynamometer grid (speeds x forces), see the module text.

    ``fleet`` and ``braking`` are the run's (they matter for ``testbed`` only).
    """
    if plant_model not in PLANT_MODELS:
        raise InputError(f"measured_loss_map.plant_model: must be one of {', '.join(PLANT_MODELS)}, "
                         f"got {plant_model!r}")
    v, f = SPEED_GRID_MPS.copy(), FORCE_GRID_N.copy()
    if plant_model == "testbed":
        return LossMap(v, f, testbed_loss_w(v, f, fleet, braking))
    params = vtype_params(bus_vtype_xml(plant_model))
    loss = ((lambda vv, ff: mmpevem_loss_w(vv, ff, MmpevemDrive.from_vtype(params)))
            if plant_model == "mmpevem"
            else (lambda vv, ff: energy_model_loss_w(vv, ff, EnergyModelDrive.from_vtype(params))))
    return LossMap.from_function(loss, v, f)


def ecp_loss_map(name: str, plant_model: str, fleet: FleetDistributions = FleetDistributions(),
                 braking: Braking = Braking()) -> LossMap:
    """The ECP's loss map for ``--ecp-loss-map name`` against the truth ``plant_model``."""
    if name not in ECP_LOSS_MAPS:
        raise InputError(f"--ecp-loss-map: unknown loss map {name!r} (known: {', '.join(ECP_LOSS_MAPS)})")
    return DEFAULT_LOSS_MAP if name == "default" else measured_loss_map(plant_model, fleet, braking)
