"""The true vehicle fleet of the co-simulation: SUMO state in, ECP sensor signals out.

Every step the coupling hands :meth:`Plant.step` a :class:`SumoState` for all buses (arrays
over buses, in one fixed bus order). The plant computes the true HV power with its own
physics (:mod:`~scenarios.plant.powertrain`: road loads with wind, PMSM loss map, gear,
braking blend and limits; :mod:`~scenarios.plant.cabin`: the auxiliaries from a cabin
thermal model) and each bus's TRUE parameters, updates the battery and returns

* :class:`EcpInputs`: only what the paper's bus gives its on-line ECP (GPS lon/lat, speed,
  ECAS weight raw and processed, HV voltage and current, standstill / kneeling / pedal flags);
* :class:`PlantTruth`: the true values for evaluation (power, mass, SOC, energy, faults).

Nothing of the model under test (``ecp/``) is used but its error type.

Power is evaluated at the step's mean speed ``v - a dt / 2``: SUMO (Euler update) reports
the end-of-step speed ``v`` and ``a = (v - v_prev) / dt``; the mean speed makes the kinetic
energy over a step exact.

The per-step physics of the whole fleet is one compiled call
(:func:`scenarios.plant._kernels.fleet_step`), bit-equal to the numpy statement of the
modules above (kept as :class:`scenarios.plant.reference.NumpyPlant`).

Doors at a stop: after :meth:`Plant.at_stop` the plant runs the stop's door cycle itself
(doors closed for ``door_open_delay_s``, open for the passenger exchange, closed for
``door_close_s`` before the bus pulls away); kneeling only while the doors are open. Without
an exchange (a stop the plant was not told of) ``SumoState.doors_open`` is taken as given.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from ecp.errors import InputError

from . import _kernels as k
from ._validate import check_number
from .battery import BatteryParams
from .cabin import CabinParams
from .fleet import TrueBus
from .powertrain import Braking, Powertrain, air_density_kgpm3
from .passengers import PassengerDemand, StopExchange, exchange
from .sensors import NoiseStreams, SensorParams, ecas_raw_weight_kg

XyToLonLat = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class SumoState:
    """State of all buses after a SUMO step, arrays (n_buses,).

    Attributes
    ----------
    speed_mps : speed at the end of the step [m/s], >= 0 (traci ``getSpeed``).
    accel_mps2 : acceleration over the step [m/s^2] (traci ``getAcceleration``).
    slope_deg : road slope [deg] (traci ``getSlope``), positive uphill.
    x_m, y_m : position in the net's projected coordinates [m] (traci ``getPosition``).
    at_stop : bool, stopped at a bus stop.
    doors_open : bool, doors open (the coupling sets it while the bus dwells at a stop).
    """

    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    slope_deg: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    at_stop: np.ndarray
    doors_open: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for f in fields(self):
            kind = bool if f.name in ("at_stop", "doors_open") else float
            arr = np.asarray(getattr(self, f.name))
            if arr.ndim != 1:
                raise InputError(f"SumoState.{f.name}: must be a 1-D array over buses, got shape {arr.shape}")
            if kind is float:
                arr = arr.astype(float, copy=False)
                if not np.isfinite(arr).all():
                    raise InputError(f"SumoState.{f.name}: contains NaN or infinite values")
            elif arr.dtype != bool:
                raise InputError(f"SumoState.{f.name}: must be a boolean array, got dtype {arr.dtype}")
            n = arr.size if n is None else n
            if arr.size != n:
                raise InputError(f"SumoState.{f.name}: has {arr.size} buses, speed_mps has {n}")
            object.__setattr__(self, f.name, arr)
        if (self.speed_mps < 0).any():
            raise InputError("SumoState.speed_mps: must be >= 0")
        if (np.abs(self.slope_deg) >= 45).any():
            raise InputError("SumoState.slope_deg: must be within (-45, 45) degrees")

    @classmethod
    def unchecked(cls, speed_mps, accel_mps2, slope_deg, x_m, y_m, at_stop, doors_open) -> "SumoState":
        """A state from arrays built to the checks' terms, without the checks: for the engine's
        per-step path, whose arrays are float and bool, one value per bus, speeds clipped at 0
        and SUMO's own slopes (the checks cost about 30 us a step, a tenth of the co-simulation's
        overhead at 24 buses). Nothing else should call it: a wrong length or dtype is not
        caught here; a non-finite value still stops the step in the plant (a non-finite power)."""
        state = object.__new__(cls)
        for name, value in zip(_SUMO_STATE_FIELDS, (speed_mps, accel_mps2, slope_deg, x_m, y_m,
                                                    at_stop, doors_open)):
            object.__setattr__(state, name, value)
        return state


_SUMO_STATE_FIELDS = tuple(f.name for f in fields(SumoState))


@dataclass(frozen=True)
class EcpInputs:
    """What each bus's on-line ECP receives in a step (arrays over buses)."""

    time_s: float
    gps_lon_deg: np.ndarray
    gps_lat_deg: np.ndarray
    speed_mps: np.ndarray
    ecas_weight_kg: np.ndarray
    ecas_processed_weight_kg: np.ndarray
    hv_voltage_v: np.ndarray
    hv_current_a: np.ndarray
    standstill: np.ndarray
    kneeling: np.ndarray
    accelerator_pressed: np.ndarray


@dataclass(frozen=True)
class PlantTruth:
    """True values of a step for evaluation (arrays over buses; energies cumulative).

    ``hv_power_w = hv_voltage_v * hv_current_a`` is the battery terminal power;
    ``energy_j`` is its integral since the plant started and ``battery_loss_j`` the integral of
    ``R I^2``; their sum is the chemical energy that left the pack. ``traction_power_w`` is the
    inverter DC power after the braking blend and the regeneration limits,
    ``friction_brake_power_w`` the power the friction brakes dissipate (>= 0; with a full pack
    it includes the regeneration the battery refused). ``over_motor_power`` flags steps where
    SUMO's motion needed more than the motor's torque or power limit.
    """

    time_s: float
    hv_power_w: np.ndarray
    hv_voltage_v: np.ndarray
    hv_current_a: np.ndarray
    ocv_v: np.ndarray
    traction_power_w: np.ndarray
    wheel_force_n: np.ndarray
    aux_power_w: np.ndarray
    charger_power_w: np.ndarray
    friction_brake_power_w: np.ndarray
    mass_kg: np.ndarray
    passengers: np.ndarray
    soc: np.ndarray
    step_energy_j: np.ndarray
    energy_j: np.ndarray
    battery_loss_j: np.ndarray
    gps_outlier: np.ndarray
    gps_error_m: np.ndarray
    battery_power_limited: np.ndarray
    over_motor_power: np.ndarray
    cabin_temperature_c: np.ndarray
    doors_open: np.ndarray


def _per_bus(name: str, value, n: int, low: float, high: float) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise InputError(f"Plant.{name}: needs a scalar or {n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < low) or np.any(arr > high):
        raise InputError(f"Plant.{name}: must be finite and in [{low}, {high}]")
    return arr


#: the plant's state attributes and their rows in ``Plant._state`` (views of them)
_STATE_ROWS = (("_soc", k.S_SOC), ("_mass_kg", k.S_MASS), ("_cabin_c", k.S_CABIN),
               ("_ecas_held", k.S_ECAS_HELD), ("_energy_j", k.S_ENERGY), ("_loss_j", k.S_LOSS),
               ("_stop_t0", k.S_STOP_T0), ("_doors_from_s", k.S_DOORS_FROM),
               ("_doors_to_s", k.S_DOORS_TO))


def _fleet_constants(braking: Braking, cabin: CabinParams, battery: BatteryParams,
                     sensors: SensorParams) -> np.ndarray:
    """The fleet-wide constants of :func:`~scenarios.plant._kernels.fleet_step` (entries
    ``F_*``); differences are formed as the numpy statement forms them on every call."""
    b, c, p = braking, cabin, sensors
    values = {
        k.F_BLEND_START: b.blend_start_mps2, k.F_BLEND_RANGE: b.blend_full_mps2 - b.blend_start_mps2,
        k.F_HARD_LOSS: 1.0 - b.hard_brake_electric_share, k.F_FADE_LOW: b.regen_fade_low_mps,
        k.F_FADE_RANGE: b.regen_fade_high_mps - b.regen_fade_low_mps,
        k.F_LIMITS: float(b.electric_limits),
        k.F_FRESH_AIR: c.fresh_air_kg_per_s, k.F_DOOR_AIR: c.door_air_kg_per_s,
        k.F_PAX_HEAT: c.passenger_heat_w, k.F_UA: c.conductance_w_per_k,
        k.F_HEAT_CAP_J: c.heat_capacity_j_per_k, k.F_HEAT_SET: c.heat_set_c,
        k.F_COOL_SET: c.cool_set_c, k.F_CTRL_TIME: c.control_time_s,
        k.F_HEATING_W: c.heating_capacity_w, k.F_COOLING_W: c.cooling_capacity_w,
        k.F_COP_COOL: c.cop_cool,
        k.F_CELLS: battery.series_cells, k.F_R_TEMP: battery._curve[2],
        k.F_LOW_GAIN: battery.low_soc_resistance_gain, k.F_LOW_THR: battery.low_soc_threshold,
        k.F_MAX_DIS: battery.max_discharge_power_w, k.F_MAX_CHG: battery.max_charge_power_w,
        k.F_CV_RANGE: 1.0 - battery.cv_start_soc, k.F_CAPACITY_AS: battery.capacity_as,
        k.F_STANDSTILL: p.standstill_speed_mps, k.F_PEDAL: p.pedal_threshold_w,
        k.F_ECAS_GAIN: p.ecas_accel_gain_per_mps2, k.F_KNEEL_FRAC: p.ecas_kneel_fraction,
        k.F_ECAS_NOISE: p.ecas_noise_fraction, k.F_GPS_STD: p.gps_std_m,
        k.F_GPS_P: p.gps_outlier_probability, k.F_GPS_OUT_STD: p.gps_outlier_std_m,
        k.F_SPEED_STD: p.speed_noise_std_mps, k.F_VOLT_STD: p.voltage_noise_std_v,
        k.F_CURR_STD: p.current_noise_std_a, k.F_AT_BATTERY: float(p.current_location == "battery")}
    assert sorted(values) == list(range(k.N_FLEET))
    out = np.empty(k.N_FLEET)
    for key, value in values.items():
        out[key] = value
    return out


class Plant:
    """All true buses of a scenario, stepped together.

    Parameters
    ----------
    buses : the true buses (from :func:`~scenarios.plant.fleet.draw_fleet`), in the order of
        the arrays of every :class:`SumoState`.
    xy_to_lonlat : vectorised ``(x_m, y_m) -> (lon_deg, lat_deg)`` of the net's projection.
    battery, sensors, demand : pack, sensor and passenger-demand parameters.
    initial_soc : SOC at start [-], scalar or per bus.
    initial_passengers : passengers on board at start, scalar or per bus (<= capacity).
    braking : blending of the electric and friction brakes (fleet-wide).
    """

    def __init__(self, buses: Sequence[TrueBus], xy_to_lonlat: XyToLonLat, *,
                 battery: BatteryParams = BatteryParams(), sensors: SensorParams = SensorParams(),
                 demand: PassengerDemand = PassengerDemand(), initial_soc=0.9,
                 initial_passengers=0, braking: Braking = Braking()):
        buses = tuple(buses)
        if not buses or not all(isinstance(b, TrueBus) for b in buses):
            raise InputError("Plant.buses: need a non-empty sequence of TrueBus")
        if not callable(xy_to_lonlat):
            raise InputError("Plant.xy_to_lonlat: must be a callable (x_m, y_m) -> (lon_deg, lat_deg)")
        n = len(buses)
        self.buses, self.n_buses = buses, n
        if not isinstance(braking, Braking):
            raise InputError("Plant.braking: must be a scenarios.plant.powertrain.Braking")
        if len({b.cabin for b in buses}) != 1:
            raise InputError("Plant.buses: all buses must share one CabinParams (one fleet)")
        self.battery, self.sensors, self.demand, self.braking = battery, sensors, demand, braking
        self._to_lonlat = xy_to_lonlat
        self._pt = Powertrain.stack([b.powertrain for b in buses])
        self._cabin = buses[0].cabin
        col = lambda name: np.array([getattr(b, name) for b in buses], dtype=float)  # noqa: E731
        self._empty_kg, self._pax_kg = col("empty_mass_kg"), col("passenger_mass_kg")
        self._capacity = np.array([b.capacity_passengers for b in buses], dtype=np.int64)
        self._c_r, self._v_cr, self._cda = col("rolling_coef"), col("rolling_speed_mps"), col("drag_area_m2")
        self._ambient_c = col("ambient_temperature_c")
        self._rho = air_density_kgpm3(self._ambient_c)
        wind, towards = col("wind_speed_mps"), col("wind_from_rad")
        self._wind_xy = np.column_stack([wind * np.cos(towards), wind * np.sin(towards)])
        self._aux_base_w, self._hvac_scale = col("aux_base_w"), col("hvac_scale")
        self._cabin_c = self._cabin.initial_temperature_c(self._ambient_c)
        self._bias, self._kneels = col("ecas_bias_fraction"), np.array([b.kneels for b in buses])
        self._speed_scale, self._offset_a = col("speed_scale"), col("current_offset_a")
        # the door cycle of the current stop: arrival time, doors-open window [s after arrival]
        self._stop_t0 = np.full(n, np.nan)
        self._doors_from_s, self._doors_to_s = np.zeros(n), np.zeros(n)
        self._noise = NoiseStreams([b.seed_sequence(1) for b in buses])
        self._pax_rngs = [np.random.default_rng(b.seed_sequence(2)) for b in buses]
        self._soc = _per_bus("initial_soc", initial_soc, n, 0.0, 1.0)
        pax = _per_bus("initial_passengers", initial_passengers, n, 0, np.inf)
        if np.any(pax != np.round(pax)) or np.any(pax > self._capacity):
            raise InputError("Plant.initial_passengers: must be whole numbers within each bus's capacity")
        self._passengers = pax.astype(np.int64)
        self._mass_kg = self._empty_kg + self._pax_kg * self._passengers
        # Before the first valid registration the processed weight holds a reading at rest.
        self._ecas_held = self._mass_kg * (1.0 + self._bias)
        self._energy_j = np.zeros(n)
        self._loss_j = np.zeros(n)
        self._time_s = 0.0
        self._stop_log: list[dict] = []
        self._departure_log: list[dict] = []
        self._pack()

    def _pack(self) -> None:
        """The packed arrays of :func:`~scenarios.plant._kernels.fleet_step` (its dispatch costs
        per argument): per-bus constants, fleet constants, the OCV curve, and the state, whose
        rows the state attributes become (at_stop and start_trip write through them)."""
        n, pt = self.n_buses, self._pt
        bus = np.empty((k.N_BUS_ROWS, n))
        rows = {k.B_ROLL: self._c_r, k.B_ROLL_SPEED: self._v_cr,
                k.B_AERO: 0.5 * self._rho * self._cda,  # the left-to-right product of road_load_n
                k.B_WIND_X: self._wind_xy[:, 0], k.B_WIND_Y: self._wind_xy[:, 1],
                k.B_AMBIENT: self._ambient_c, k.B_AUX_BASE: self._aux_base_w,
                k.B_HVAC_SCALE: self._hvac_scale,
                k.B_COP_HEAT: self._cabin.heating_cop(self._ambient_c),  # a constant of the bus
                k.B_ECAS_BIAS: self._bias, k.B_KNEELS: self._kneels,
                k.B_SPEED_SCALE: self._speed_scale, k.B_OFFSET: self._offset_a,
                k.B_INERTIA: pt.rotating_inertia_kg, k.B_RADIUS: pt.wheel_radius_m,
                k.B_RATIO: pt.gear_ratio, k.B_GEAR_EFF: pt.gear_efficiency,
                k.B_DRAG_SHAFT: pt.gear_drag_nm / pt.gear_ratio,
                k.B_RATIO_EFF: pt.gear_ratio * pt.gear_efficiency,
                k.B_T_PEAK: pt.motor_peak_torque_nm, k.B_P_PEAK: pt.motor_peak_power_w,
                k.B_T_REGEN: pt.regen_peak_torque_nm, k.B_P_REGEN: pt.regen_limit_w,
                k.B_BASE_SPEED: pt.base_speed_radps,
                k.B_COPPER: pt.copper_fraction + pt.inverter_conduction_fraction,
                k.B_FW2: 2.0 * pt.field_weakening_current, k.B_HYST: pt.hysteresis_fraction,
                k.B_EDDY: pt.eddy_fraction, k.B_FRICTION: pt.friction_fraction,
                k.B_SWITCHING: pt.inverter_switching_fraction, k.B_INV_STANDBY: pt.inverter_standby_w}
        assert sorted(rows) == list(range(k.N_BUS_ROWS))
        for row, value in rows.items():
            bus[row] = value
        self._bus_k = bus
        self._fleet_k = _fleet_constants(self.braking, self._cabin, self.battery, self.sensors)
        grid, volts, _ = self.battery._curve
        slopes = np.zeros(grid.size)
        slopes[:-1] = (volts[1:] - volts[:-1]) / (grid[1:] - grid[:-1])  # as np.interp's
        self._curve_k = np.ascontiguousarray([grid, volts, slopes])
        state = np.empty((k.N_STATE, n))
        for row, value in ((k.S_SOC, self._soc), (k.S_MASS, self._mass_kg), (k.S_CABIN, self._cabin_c),
                           (k.S_ECAS_HELD, self._ecas_held), (k.S_ENERGY, self._energy_j),
                           (k.S_LOSS, self._loss_j), (k.S_HEAD_X, 0.0), (k.S_HEAD_Y, 0.0),
                           (k.S_LAST_X, 0.0), (k.S_LAST_Y, 0.0), (k.S_STOP_T0, self._stop_t0),
                           (k.S_DOORS_FROM, self._doors_from_s), (k.S_DOORS_TO, self._doors_to_s)):
            state[row] = value
        self._state = state
        self._link_state()
        self._has_last = False  # no position seen yet: no heading, no wind component
        self._trig = np.empty((3, n))
        self._no_charger, self._all_on = np.zeros(n), np.zeros(n, dtype=bool)

    def _link_state(self) -> None:
        """Make the state attributes views of the kernel's state rows again."""
        for name, row in _STATE_ROWS:
            setattr(self, name, self._state[row])

    def __setstate__(self, state: dict) -> None:
        # pickle and deepcopy copy each view on its own: link them to the state rows again
        self.__dict__.update(state)
        self._link_state()

    # --- read-only views ----------------------------------------------------------------
    @property
    def soc(self) -> np.ndarray:
        return self._soc.copy()

    @property
    def mass_kg(self) -> np.ndarray:
        return self._mass_kg.copy()

    @property
    def passengers(self) -> np.ndarray:
        return self._passengers.copy()

    @property
    def time_s(self) -> float:
        return self._time_s

    @property
    def cabin_temperature_c(self) -> np.ndarray:
        return self._cabin_c.copy()

    # --- per step -----------------------------------------------------------------------
    def step(self, dt_s: float, sumo_state: SumoState,
             charger_power_w=None, aux_off=None, standby_w: float = 0.0) -> tuple[EcpInputs, PlantTruth]:
        """Advance all buses by ``dt_s`` [s] to the state SUMO reports.

        ``charger_power_w`` (optional, array (n,) >= 0) is the power a charger offers each
        bus's terminals in this step [W]; it is netted with the bus's own demand.
        ``aux_off`` (optional, bool (n,)): buses parked with their auxiliaries switched off
        (:class:`scheduler.parked.ParkedAuxRule`): no HVAC (the cabin drifts) and the standby
        load ``standby_w`` [W] instead of the base load.
        """
        st = self._checked_state(dt_s, sumo_state)
        charger, off = self._step_inputs(charger_power_w, aux_off, standby_w)
        t_new = self._time_s + dt_s
        trig = self._trig  # in numpy: its SIMD tan and arctan are not the C library's
        np.radians(st.slope_deg, out=trig[0])
        np.tan(trig[0], out=trig[0])
        np.arctan(trig[0], out=trig[0])
        np.cos(trig[0], out=trig[1])
        np.sin(trig[0], out=trig[2])
        status, out, flags = k.fleet_step(
            self._bus_k, self._fleet_k, self._curve_k, self._state, self._passengers, st.speed_mps,
            st.accel_mps2, st.x_m, st.y_m, trig, charger, st.at_stop, st.doors_open, off,
            self._noise.next_row(), float(dt_s), t_new, float(standby_w), self._has_last)
        self._has_last = True
        if status == k.BAD_POWER:
            raise InputError("battery_step.power_w: contains NaN or infinite values")
        if status == k.BAD_SOC:
            raise InputError("battery_step.soc: must be finite and in [0, 1]")
        self._time_s = t_new
        return self._outputs(out, flags, charger)

    def _checked_state(self, dt_s: float, sumo_state) -> SumoState:
        """``sumo_state`` once the step length [s] and its bus count are checked."""
        check_number("Plant.step", "dt_s", dt_s, low=0, low_open=True)
        if not isinstance(sumo_state, SumoState):
            raise InputError("Plant.step.sumo_state: must be a SumoState")
        if sumo_state.speed_mps.size != self.n_buses:
            raise InputError(f"Plant.step.sumo_state: has {sumo_state.speed_mps.size} buses, "
                             f"the plant has {self.n_buses}")
        return sumo_state

    def _step_inputs(self, charger_power_w, aux_off, standby_w) -> tuple[np.ndarray, np.ndarray]:
        """The checked charger power [W] and auxiliaries-off flags of a step (arrays (n,))."""
        n = self.n_buses
        if charger_power_w is None:
            charger = self._no_charger
        else:
            charger = np.asarray(charger_power_w, dtype=float)
            if charger.shape != (n,) or not np.isfinite(charger).all() or (charger < 0).any():
                raise InputError(f"Plant.step.charger_power_w: needs {n} finite values >= 0")
        if aux_off is None:
            return charger, self._all_on
        off = np.asarray(aux_off, dtype=bool)
        if off.shape != (n,):
            raise InputError(f"Plant.step.aux_off: needs {n} booleans")
        check_number("Plant.step", "standby_w", standby_w, low=0)
        return charger, off

    def _outputs(self, out: np.ndarray, flags: np.ndarray, charger: np.ndarray) -> tuple[EcpInputs, PlantTruth]:
        """The step's ECP inputs and true values from the kernel's output rows.

        The rows are unpacked in one go, in the order of the ``O_*`` and ``OB_*`` constants
        (cheaper than two dozen index look-ups); the bit-equality test catches a misorder.
        """
        (gps_x, gps_y, speed, ecas_raw, ecas_held, hv_v_sensed, hv_i_sensed, power, voltage,
         current, ocv, traction, force, aux, friction, mass, soc, step_e, energy, loss, gps_error,
         cabin, _request, _v_mean) = out
        standstill, kneeling, pedal, outlier, limited, over, doors = flags
        n = self.n_buses
        lon, lat = self._to_lonlat(gps_x, gps_y)
        lon, lat = np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)
        if lon.shape != (n,) or lat.shape != (n,):
            raise InputError(f"Plant.xy_to_lonlat: returned shapes {lon.shape}, {lat.shape}, expected ({n},)")
        t = self._time_s
        ecp = EcpInputs(
            time_s=t, gps_lon_deg=lon, gps_lat_deg=lat, speed_mps=speed, ecas_weight_kg=ecas_raw,
            ecas_processed_weight_kg=ecas_held, hv_voltage_v=hv_v_sensed, hv_current_a=hv_i_sensed,
            standstill=standstill, kneeling=kneeling, accelerator_pressed=pedal)
        truth = PlantTruth(
            time_s=t, hv_power_w=power, hv_voltage_v=voltage, hv_current_a=current, ocv_v=ocv,
            traction_power_w=traction, wheel_force_n=force, aux_power_w=aux,
            charger_power_w=charger if charger is not self._no_charger else np.zeros(n),
            friction_brake_power_w=friction, mass_kg=mass, passengers=self._passengers.copy(),
            soc=soc, step_energy_j=step_e, energy_j=energy, battery_loss_j=loss,
            gps_outlier=outlier, gps_error_m=gps_error, battery_power_limited=limited,
            over_motor_power=over, cabin_temperature_c=cabin, doors_open=doors)
        return ecp, truth

    # --- trips --------------------------------------------------------------------------
    def start_trip(self, bus_index: int, time_s: float | None = None,
                   rng: np.random.Generator | None = None) -> int:
        """Board the load bus ``bus_index`` leaves the terminal with; returns it [passengers].

        The load is Binomial(capacity, ``demand.start_fraction(time of day)``) (0 with
        ``start_load = "empty"``), drawn from the bus's passenger stream unless ``rng`` is
        given; ``time_s`` defaults to the plant's clock. The bus boarded standing at the
        terminal with doors then closed, so its ECAS registers the new weight before it
        pulls out. Logged in :meth:`departure_log`.
        """
        k = self._bus(bus_index, "start_trip")
        t = self._time_s if time_s is None else float(time_s)
        frac = self.demand.start_fraction(t)
        r = rng if rng is not None else self._pax_rngs[k]
        load = int(r.binomial(int(self._capacity[k]), frac)) if frac > 0 else 0
        before = int(self._passengers[k])
        self._passengers[k] = load
        self._mass_kg[k] = self._empty_kg[k] + self._pax_kg[k] * load
        # the reading at rest with doors closed (its noise averages out over the standing time)
        raw = ecas_raw_weight_kg(self._mass_kg[k:k + 1], 0.0, False, self._bias[k:k + 1],
                                 np.zeros(1), self.sensors)
        self._ecas_held[k] = float(raw[0])
        self._departure_log.append({"time_s": t, "bus_index": k, "on_board_before": before,
                                    "start_fraction": frac, "on_board_after": load,
                                    "mass_kg": float(self._mass_kg[k])})
        return load

    def _bus(self, bus_index, where: str) -> int:
        if isinstance(bus_index, bool) or not isinstance(bus_index, (int, np.integer)) \
                or not 0 <= bus_index < self.n_buses:
            raise InputError(f"Plant.{where}.bus_index: must be an integer in [0, {self.n_buses}), got {bus_index!r}")
        return int(bus_index)

    # --- at stops -----------------------------------------------------------------------
    def at_stop(self, bus_index: int, stop_id: str, rng: np.random.Generator | None = None,
                *, terminus: bool = False) -> float:
        """Exchange passengers of bus ``bus_index`` at ``stop_id``; returns the dwell [s].

        Draws from the bus's own passenger stream unless ``rng`` is given; updates the bus's
        passenger count and mass (applied from the next :meth:`step`) and logs the exchange.
        """
        k = self._bus(bus_index, "at_stop")
        ex: StopExchange = exchange(self.demand, stop_id, int(self._passengers[k]),
                                    int(self._capacity[k]), rng if rng is not None else self._pax_rngs[k],
                                    terminus=terminus)
        self._passengers[k] = ex.on_board_after
        self._mass_kg[k] = self._empty_kg[k] + self._pax_kg[k] * ex.on_board_after
        self._stop_t0[k] = self._time_s
        self._doors_from_s[k] = self.demand.door_open_delay_s
        self._doors_to_s[k] = self.demand.door_open_delay_s + ex.doors_open_s
        self._stop_log.append({"time_s": self._time_s, "bus_index": k, "stop_id": stop_id,
                               "on_board_before": ex.on_board_before, "alightings": ex.alightings,
                               "boardings": ex.boardings, "denied": ex.denied,
                               "on_board_after": ex.on_board_after, "dwell_s": ex.dwell_s,
                               "mass_kg": float(self._mass_kg[k])})
        return ex.dwell_s

    def departure_log(self) -> pd.DataFrame:
        """The load of every trip start so far (:meth:`start_trip`), one row each."""
        cols = ["time_s", "bus_index", "on_board_before", "start_fraction", "on_board_after", "mass_kg"]
        return pd.DataFrame(self._departure_log, columns=cols)

    def stop_log(self) -> pd.DataFrame:
        """All passenger exchanges so far, one row each (tidy; units in column names)."""
        cols = ["time_s", "bus_index", "stop_id", "on_board_before", "alightings", "boardings",
                "denied", "on_board_after", "dwell_s", "mass_kg"]
        return pd.DataFrame(self._stop_log, columns=cols)
