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

from ._validate import check_number
from .battery import BatteryParams, battery_step
from .cabin import cabin_step
from .fleet import TrueBus
from .powertrain import Braking, Powertrain, air_density_kgpm3, road_load_n, traction_power
from .passengers import PassengerDemand, StopExchange, exchange
from .sensors import (NoiseStreams, SensorParams, ecas_raw_weight_kg, gps_fix,
                      measured_speed_mps, process_ecas_weight)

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
        self._heading_xy = np.zeros((n, 2))  # unit vector of the last motion; 0: not moved yet
        self._last_xy: np.ndarray | None = None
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
        check_number("Plant.step", "dt_s", dt_s, low=0, low_open=True)
        st = sumo_state
        if not isinstance(st, SumoState):
            raise InputError("Plant.step.sumo_state: must be a SumoState")
        n = self.n_buses
        if st.speed_mps.size != n:
            raise InputError(f"Plant.step.sumo_state: has {st.speed_mps.size} buses, the plant has {n}")
        if charger_power_w is None:
            charger = np.zeros(n)
        else:
            charger = np.asarray(charger_power_w, dtype=float)
            if charger.shape != (n,) or not np.isfinite(charger).all() or (charger < 0).any():
                raise InputError(f"Plant.step.charger_power_w: needs {n} finite values >= 0")
        p, noise = self.sensors, self._noise.next()
        a = st.accel_mps2
        v_mean = np.maximum(st.speed_mps - 0.5 * a * dt_s, 0.0)
        grade = np.tan(np.radians(st.slope_deg))
        road = road_load_n(v_mean, self._mass_kg, grade, rolling_coef=self._c_r,
                           rolling_speed_mps=self._v_cr, drag_area_m2=self._cda,
                           air_density=self._rho, head_wind_mps=self._head_wind(st))
        tr = traction_power(a, v_mean, self._mass_kg, road, self._pt, self.braking)
        p_trac, friction, force = tr.dc_power_w, tr.friction_brake_w, tr.wheel_force_n
        t_new = self._time_s + dt_s
        standstill = st.speed_mps < p.standstill_speed_mps
        doors = self._doors(st, standstill, t_new)
        off = None
        if aux_off is not None:
            off = np.asarray(aux_off, dtype=bool)
            if off.shape != (n,):
                raise InputError(f"Plant.step.aux_off: needs {n} booleans")
            check_number("Plant.step", "standby_w", standby_w, low=0)
        self._cabin_c, aux_w = cabin_step(self._cabin, self._cabin_c, self._ambient_c,
                                          self._passengers, doors, dt_s, self._hvac_scale,
                                          None if off is None else ~off)
        aux_w = aux_w + (self._aux_base_w if off is None
                         else np.where(off, np.minimum(standby_w, self._aux_base_w), self._aux_base_w))
        request = p_trac + aux_w - charger
        bat = battery_step(self.battery, self._soc, request, dt_s)
        # Regeneration the pack refuses (full or cold) goes to the friction brakes too.
        refused = np.where(bat.power_limited & (request < 0),
                           np.minimum(bat.power_w - request, np.maximum(-p_trac, 0.0)), 0.0)
        p_trac = p_trac + refused
        friction = friction + refused
        self._soc = bat.soc
        step_e = bat.power_w * dt_s
        self._energy_j = self._energy_j + step_e
        self._loss_j = self._loss_j + bat.internal_loss_w * dt_s
        self._time_s = t_new

        wheel_w = force * v_mean
        pedal = wheel_w > p.pedal_threshold_w
        kneeling = self._kneels & doors & standstill
        raw = ecas_raw_weight_kg(self._mass_kg, a, kneeling, self._bias, noise, p)
        self._ecas_held = process_ecas_weight(raw, self._ecas_held, standstill, kneeling, pedal)
        gx, gy, outlier = gps_fix(st.x_m, st.y_m, noise, p)
        lon, lat = self._to_lonlat(gx, gy)
        lon, lat = np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)
        if lon.shape != (n,) or lat.shape != (n,):
            raise InputError(f"Plant.xy_to_lonlat: returned shapes {lon.shape}, {lat.shape}, expected ({n},)")
        sensed_i = bat.current_a if p.current_location == "battery" \
            else p_trac / bat.terminal_voltage_v
        ecp = EcpInputs(
            time_s=self._time_s, gps_lon_deg=lon, gps_lat_deg=lat,
            speed_mps=measured_speed_mps(st.speed_mps, self._speed_scale, noise, p),
            ecas_weight_kg=raw, ecas_processed_weight_kg=self._ecas_held.copy(),
            hv_voltage_v=bat.terminal_voltage_v + p.voltage_noise_std_v * noise["voltage"],
            hv_current_a=sensed_i + self._offset_a + p.current_noise_std_a * noise["current"],
            standstill=standstill, kneeling=kneeling, accelerator_pressed=pedal)
        truth = PlantTruth(
            time_s=self._time_s, hv_power_w=bat.power_w, hv_voltage_v=bat.terminal_voltage_v,
            hv_current_a=bat.current_a, ocv_v=bat.ocv_v, traction_power_w=p_trac,
            wheel_force_n=force, aux_power_w=aux_w, charger_power_w=charger,
            friction_brake_power_w=friction, mass_kg=self._mass_kg.copy(),
            passengers=self._passengers.copy(), soc=self._soc.copy(), step_energy_j=step_e,
            energy_j=self._energy_j.copy(), battery_loss_j=self._loss_j.copy(),
            gps_outlier=outlier, gps_error_m=np.hypot(gx - st.x_m, gy - st.y_m),
            battery_power_limited=bat.power_limited, over_motor_power=tr.over_torque,
            cabin_temperature_c=self._cabin_c.copy(), doors_open=doors)
        return ecp, truth

    def _head_wind(self, st: SumoState) -> np.ndarray:
        """Head-wind component along each bus's direction of travel [m/s] (< 0: tail wind).

        The direction is that of the last position change of more than 0.5 m (SUMO reports
        positions, not headings); a bus that has not moved yet feels no wind component.
        """
        xy = np.column_stack([st.x_m, st.y_m])
        if self._last_xy is not None:
            d = xy - self._last_xy
            dist = np.hypot(d[:, 0], d[:, 1])
            moved = (dist > 0.5) & (dist < 200.0)  # a jump: a new trip placed elsewhere
            self._heading_xy[moved] = d[moved] / dist[moved, None]
            self._last_xy = np.where((dist > 0.5)[:, None], xy, self._last_xy)
        else:
            self._last_xy = xy
        return -np.sum(self._heading_xy * self._wind_xy, axis=1)

    def _doors(self, st: SumoState, standstill: np.ndarray, t_new: float) -> np.ndarray:
        """Doors open in this step: the plant's door cycle of the stop, else SUMO's flag."""
        in_cycle = np.isfinite(self._stop_t0) & st.at_stop
        since = t_new - np.where(in_cycle, self._stop_t0, 0.0)
        cycle_open = (since > self._doors_from_s) & (since <= self._doors_to_s)
        self._stop_t0[~st.at_stop] = np.nan  # the bus left: the cycle is over
        return np.where(in_cycle, cycle_open, st.doors_open & st.at_stop) & standstill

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
