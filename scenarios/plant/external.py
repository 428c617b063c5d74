r"""A second truth written by others: SUMO's own electric-vehicle models drive the HV signals.

``[plant] model`` selects where the true traction power comes from:

``"testbed"``
    the testbed's own powertrain (:class:`~scenarios.plant.Plant`), the default;
``"mmpevem"``
    SUMO's MMPEVEM (Koch et al., "Accurate physics-based modeling of electric vehicle energy
    consumption in the SUMO traffic microsimulator", ITSC 2021, DOI
    10.1109/ITSC48978.2021.9564463; implemented in SUMO by K. Badalian, RWTH Aachen MMP):
    single-gear transmission with constant efficiency, motor + inverter losses interpolated
    from a power-loss map over motor speed and torque, torque and power limits for motoring
    and recuperation;
``"sumo_energy"``
    SUMO's Energy model (Kurczveil, Lopez, Schnieder 2014; emission class
    ``Energy/unknown``): potential, kinetic and rotating-mass energy plus air and rolling
    resistance, over constant propulsion and recuperation efficiencies, no regeneration limit.

SUMO computes the power for each bus's own speed, acceleration and slope in every step; the
coupling reads it (``vehicle.getElectricityConsumption``) and this module turns it into what
the bus's ECP sees, so the ECP still gets only sensor signals. Everything else of the true
bus is the testbed plant's and held equal between the truths: the driver (SUMO), the
passengers and mass (SUMO's vehicle mass is set to the plant's mass at every stop), the
auxiliary power, the battery (OCV, resistance, limits), GPS, ECAS, speed-sensor and
HV-sensor noise (the very same draws).

Units: SUMO 1.28 returns ``getElectricityConsumption`` as a rate in Wh/s (measured: halving
the step length doubles the sum of the per-step values over a trip, for both models), so the
power is ``P = 3600 * rate`` [W] whatever the step length; with the 1 s step it equals the Wh
of the step.

Notes
-----
Both models are given the battery terminal out of their scope: MMPEVEM's
``internalBatteryResistance`` is set to 1e-4 Ohm (its formula divides by the resistance, 0
gives NaN; at 250 A it costs 6 W) and both get ``constantPowerIntake = 0``; the testbed's
battery then adds its own ``R I^2`` and the plant's auxiliary power:

.. math:: P_{bat,req} = P_{SUMO} + P_{aux} - P_{charger}

and :func:`scenarios.plant.battery.battery_step` gives ``U = U_{ocv} - R I`` and ``I``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ebus.glossary import J_PER_WH
from ecp.errors import InputError

from ._validate import check_number
from .battery import BatteryParams, battery_step

#: the values of ``[plant] model``
PLANT_MODELS = ("testbed", "mmpevem", "sumo_energy")
#: the models whose traction power comes from SUMO
EXTERNAL_MODELS = PLANT_MODELS[1:]


@dataclass(frozen=True)
class BusPowertrain:
    r"""A 12 m battery-electric city bus as SUMO's models see it (vType parameters).

    Parameters
    ----------
    mass_kg : vType mass [kg]; SUMO's vehicle mass is reset to the plant's true mass.
    wheel_radius_m : dynamic rolling radius [m] (275/70 R22.5 city-bus tyre, about 0.48 m).
    gear_ratio : motor speed / wheel speed [-] (central motor through the axle).
    gear_efficiency : transmission efficiency [-], both directions.
    max_torque_nm, max_power_w : motoring limits of the motor. MMPEVEM returns NaN (state
        invalid) whenever SUMO's driver asks for more, so they sit above what the driver
        asks (1.0 m/s^2 up to 80 km/h); the real 250 kW limit is not modelled.
    max_regen_torque_nm, max_regen_power_w : recuperation limits (the rest is friction).
    rotating_inertia_kgm2 : wheels, axle and motor referred to the wheel [kg m^2]; the
        Energy model takes it as the mass ``J / r^2`` [kg].
    roll_drag : rolling-resistance coefficient [-].
    air_drag, front_area_m2 : drag coefficient [-] and frontal area [m^2].
    propulsion_efficiency, recuperation_efficiency : the Energy model's constant efficiencies.
    copper_w_per_nm2, iron_w_per_rpm, windage_w_per_rpm2, inverter_idle_w,
    inverter_loss_fraction : the loss separation of :func:`motor_inverter_loss_w`.
    map_max_speed_rpm : upper end of the power-loss map's speed axis [rpm].
    """

    mass_kg: float = 13000.0
    wheel_radius_m: float = 0.478
    gear_ratio: float = 6.2
    gear_efficiency: float = 0.97
    max_torque_nm: float = 2600.0
    max_power_w: float = 450e3
    max_regen_torque_nm: float = 2600.0
    max_regen_power_w: float = 150e3
    rotating_inertia_kgm2: float = 140.0
    roll_drag: float = 0.008
    air_drag: float = 0.65
    front_area_m2: float = 7.6
    propulsion_efficiency: float = 0.9
    recuperation_efficiency: float = 0.8
    copper_w_per_nm2: float = 0.005
    iron_w_per_rpm: float = 0.8
    windage_w_per_rpm2: float = 2.9e-4
    inverter_idle_w: float = 300.0
    inverter_loss_fraction: float = 0.01
    map_max_speed_rpm: float = 4000.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check_number("BusPowertrain", f.name, getattr(self, f.name), low=0.0)
        for name in ("gear_efficiency", "propulsion_efficiency", "recuperation_efficiency"):
            check_number("BusPowertrain", name, getattr(self, name), low=0.0, high=1.0,
                         low_open=True)
        for name in ("mass_kg", "wheel_radius_m", "gear_ratio", "max_torque_nm",
                     "max_power_w", "map_max_speed_rpm"):
            check_number("BusPowertrain", name, getattr(self, name), low=0.0, low_open=True)

    @property
    def rotating_mass_kg(self) -> float:
        """``J / r^2``: the rotating parts as an extra translating mass [kg]."""
        return self.rotating_inertia_kgm2 / self.wheel_radius_m ** 2


def motor_inverter_loss_w(speed_rpm, torque_nm, pt: BusPowertrain = BusPowertrain()):
    r"""Loss of a bus PMSM and its inverter [W] at motor speed [rpm] and torque [N m].

    Notes
    -----
    The classical loss separation of a permanent-magnet machine and a two-level inverter:

    .. math::
        P_{loss} = k_{cu} M^2 + k_{fe} n + k_{w} n^2 + P_{idle} + f_{inv} |M \omega|

    copper loss with the square of the current (torque), hysteresis iron loss with speed,
    eddy-current and windage loss with its square, a constant inverter and control power, and
    conduction and switching loss proportional to the power passed. Same loss motoring and
    recuperating. The defaults give a 250 kW-class central motor a motor + inverter
    efficiency of 95 % at 1500 rpm and 500 N m, 94 % at 2500 rpm and 300 N m, 92 % at
    1000 rpm and 1500 N m and 88 % at 300 rpm and 200 N m (falling at low load and at high
    torque, the island shape of published PMSM maps); a parametric map, not a measured one.
    """
    n = np.asarray(speed_rpm, dtype=float)
    m = np.asarray(torque_nm, dtype=float)
    omega = n * (2.0 * np.pi / 60.0)
    return (pt.copper_w_per_nm2 * m * m + pt.iron_w_per_rpm * np.abs(n)
            + pt.windage_w_per_rpm2 * n * n + pt.inverter_idle_w
            + pt.inverter_loss_fraction * np.abs(m * omega))


def power_loss_map(pt: BusPowertrain = BusPowertrain(), n_speed: int = 41,
                   n_torque: int = 53) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The power-loss map over the whole operating range SUMO can reach.

    Returns
    -------
    speed_rpm : (n_speed,) from 0 to ``map_max_speed_rpm``.
    torque_nm : (n_torque,) from ``-max_regen_torque_nm`` to ``max_torque_nm``.
    loss_w : (n_torque, n_speed), :func:`motor_inverter_loss_w` on the grid (rows: torque).
    """
    speed = np.linspace(0.0, pt.map_max_speed_rpm, n_speed)
    torque = np.linspace(-pt.max_regen_torque_nm, pt.max_torque_nm, n_torque)
    n, m = np.meshgrid(speed, torque)
    return speed, torque, motor_inverter_loss_w(n, m, pt)


def sumo_rate_to_power_w(rate_wh_per_s) -> np.ndarray:
    """SUMO's electricity consumption rate [Wh/s] -> power [W]."""
    return np.asarray(rate_wh_per_s, dtype=float) * J_PER_WH


class ExternalTruthPlant:
    """The testbed plant with its traction power replaced by a SUMO model's.

    Wraps a :class:`~scenarios.plant.Plant` (passengers, aux, sensors, noise) and keeps its
    own battery state, stepped with SUMO's power. Every attribute it does not define is the
    wrapped plant's (``at_stop``, ``mass_kg``, ``stop_log``, ...); ``soc`` is its own.

    Parameters
    ----------
    plant : the testbed plant of the same buses.
    model : one of :data:`EXTERNAL_MODELS` (recorded, not interpreted).
    """

    def __init__(self, plant, model: str) -> None:
        if model not in EXTERNAL_MODELS:
            raise InputError(f"ExternalTruthPlant.model: must be one of {', '.join(EXTERNAL_MODELS)}, "
                             f"got {model!r}")
        self.plant, self.model = plant, model
        self.battery: BatteryParams = plant.battery
        self._soc = plant.soc
        self._energy_j = np.zeros(plant.n_buses)
        self._loss_j = np.zeros(plant.n_buses)
        #: steps per bus on which SUMO's model returned NaN (state invalid), taken as 0 W
        self.invalid_steps = np.zeros(plant.n_buses, dtype=np.int64)

    def __getattr__(self, name):
        return getattr(self.plant, name)

    @property
    def soc(self) -> np.ndarray:
        return self._soc.copy()

    def step(self, dt_s: float, sumo_state, charger_power_w=None, aux_off=None, standby_w: float = 0.0, *,
             traction_power_w):
        """One step: the testbed plant's sensors with the HV signals of SUMO's power.

        ``traction_power_w`` (n,) is the model's power at the inverter DC link [W] (0 for a
        bus not in SUMO; NaN counts as an invalid step and is taken as 0).
        """
        sig, truth = self.plant.step(dt_s, sumo_state, charger_power_w, aux_off, standby_w)
        p_ext = np.asarray(traction_power_w, dtype=float)
        if p_ext.shape != self._soc.shape:
            raise InputError(f"ExternalTruthPlant.step.traction_power_w: needs {self._soc.size} values")
        bad = ~np.isfinite(p_ext)
        self.invalid_steps += bad
        p_trac = np.where(bad, 0.0, p_ext)
        request = p_trac + truth.aux_power_w - truth.charger_power_w
        bat = battery_step(self.battery, self._soc, request, dt_s)
        # regeneration the pack refuses (full or cold) goes to the friction brakes
        refused = np.where(bat.power_limited & (request < 0),
                           np.minimum(bat.power_w - request, np.maximum(-p_trac, 0.0)), 0.0)
        p_trac = p_trac + refused
        self._soc = bat.soc
        step_e = bat.power_w * dt_s
        self._energy_j = self._energy_j + step_e
        self._loss_j = self._loss_j + bat.internal_loss_w * dt_s
        sig = _hv_signals(sig, truth, bat, p_trac, self.plant.sensors.current_location)
        truth = dataclasses.replace(
            truth, hv_power_w=bat.power_w, hv_voltage_v=bat.terminal_voltage_v,
            hv_current_a=bat.current_a, ocv_v=bat.ocv_v, traction_power_w=p_trac,
            friction_brake_power_w=refused, soc=self._soc.copy(), step_energy_j=step_e,
            energy_j=self._energy_j.copy(), battery_loss_j=self._loss_j.copy(),
            battery_power_limited=bat.power_limited)
        return sig, truth


def _sensed_current_a(current_a, traction_power_w, voltage_v, location: str) -> np.ndarray:
    return current_a if location == "battery" else traction_power_w / voltage_v


def _hv_signals(sig, truth, bat, p_trac, location: str):
    """The ECP's U and I for the new battery state, with the testbed's very noise draws
    (its signal minus its own true value), so that only the powertrain differs."""
    noise_u = sig.hv_voltage_v - truth.hv_voltage_v
    noise_i = sig.hv_current_a - _sensed_current_a(truth.hv_current_a, truth.traction_power_w,
                                                   truth.hv_voltage_v, location)
    sensed = _sensed_current_a(bat.current_a, p_trac, bat.terminal_voltage_v, location)
    return dataclasses.replace(sig, hv_voltage_v=bat.terminal_voltage_v + noise_u,
                               hv_current_a=sensed + noise_i)


def known_regen_limit_w(plant_model: str, regen_range_w: tuple[float, float],
                        regen_limit_ablated: bool = False) -> float | None:
    """The buses' regeneration limit as their operator knows it (a spec-sheet value) [W], for
    the ``paper_fitted`` prediction mode; None where the truth has none.

    ``testbed``: the centre of the fleet's per-bus range ``regen_range_w`` (the buses scatter
    around it); ``mmpevem``: the vType's recuperation power limit; ``sumo_energy``: none
    (SUMO's Energy model has no limit); the testbed with its limit ablated: none.
    """
    if plant_model == "mmpevem":
        return float(BusPowertrain().max_regen_power_w)
    if plant_model == "sumo_energy" or regen_limit_ablated:
        return None
    lo, hi = regen_range_w
    return 0.5 * (float(lo) + float(hi))
