"""References of :meth:`Plant.step`, not used by the plant: baselines of
``benchmarks/plant_step.py`` and oracles of the tests.

* :func:`reference_step`: the traction physics one bus at a time, scalars (the oracle of the
  vectorisation test): the same true physics with each bus's own scalar
  :class:`~scenarios.plant.powertrain.Powertrain` instead of the fleet's stacked arrays. The
  auxiliaries are given (``aux_power_w``) so that the cabin state stays out of the comparison;
  no wind (the heading needs a history).
* :class:`NumpyPlant`: the whole fleet step as the plant computed it before its compiled
  kernel (issue 15 part 1), dozens of numpy calls over the fleet's arrays, kept verbatim so
  that ``tests/scenarios/plant/test_fleet_step.py`` can hold the kernel to it bit for bit.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ecp.errors import InputError

from ._validate import check_number
from .battery import BatteryParams, battery_step
from .cabin import cabin_step
from .fleet import TrueBus
from .plant import EcpInputs, Plant, PlantTruth, SumoState
from .powertrain import Braking, Powertrain, air_density_kgpm3, road_load_n, traction_power
from .sensors import ecas_raw_weight_kg, gps_fix, measured_speed_mps, process_ecas_weight


def reference_step(buses: Sequence[TrueBus], soc, mass_kg, speed_mps, accel_mps2, slope_deg,
                   dt_s: float, aux_power_w, battery: BatteryParams = BatteryParams(),
                   braking: Braking = Braking()):
    """True traction power, battery power, current and new SOC, looping over buses.

    Returns a dict of arrays: ``traction_power_w``, ``hv_power_w``, ``hv_current_a``, ``soc``.
    """
    n = len(buses)
    out = {k: np.empty(n) for k in ("traction_power_w", "hv_power_w", "hv_current_a", "soc")}
    for k, bus in enumerate(buses):
        a, v = float(accel_mps2[k]), float(speed_mps[k])
        v_mean = max(v - 0.5 * a * dt_s, 0.0)
        grade = math.tan(math.radians(float(slope_deg[k])))
        road = road_load_n(v_mean, float(mass_kg[k]), grade, rolling_coef=bus.rolling_coef,
                           rolling_speed_mps=bus.rolling_speed_mps, drag_area_m2=bus.drag_area_m2,
                           air_density=air_density_kgpm3(bus.ambient_temperature_c),
                           head_wind_mps=0.0)
        tr = traction_power(a, v_mean, float(mass_kg[k]), road, bus.powertrain, braking)
        p_trac = float(tr.dc_power_w)
        bat = battery_step(battery, np.array([soc[k]]), np.array([p_trac + float(aux_power_w[k])]), dt_s)
        out["traction_power_w"][k] = p_trac
        out["hv_power_w"][k] = bat.power_w[0]
        out["hv_current_a"][k] = bat.current_a[0]
        out["soc"][k] = bat.soc[0]
    return out


class NumpyPlant(Plant):
    """:class:`Plant` with the numpy fleet step it had before its compiled kernel (verbatim).

    Its state arrays are its own (rebound to copies here), so that the physics below depends
    on nothing of how :class:`Plant` lays out its state; trips and stops (:meth:`Plant.at_stop`,
    :meth:`Plant.start_trip`) act on them through the same attribute names.
    """

    def __init__(self, buses, xy_to_lonlat, **options):
        super().__init__(buses, xy_to_lonlat, **options)
        buses, n = self.buses, self.n_buses
        self._pt = Powertrain.stack([b.powertrain for b in buses])
        self._cabin = buses[0].cabin
        col = lambda name: np.array([getattr(b, name) for b in buses], dtype=float)  # noqa: E731
        self._c_r, self._v_cr, self._cda = col("rolling_coef"), col("rolling_speed_mps"), col("drag_area_m2")
        self._ambient_c = col("ambient_temperature_c")
        self._rho = air_density_kgpm3(self._ambient_c)
        wind, towards = col("wind_speed_mps"), col("wind_from_rad")
        self._wind_xy = np.column_stack([wind * np.cos(towards), wind * np.sin(towards)])
        self._heading_xy = np.zeros((n, 2))  # unit vector of the last motion; 0: not moved yet
        self._last_xy = None
        self._aux_base_w, self._hvac_scale = col("aux_base_w"), col("hvac_scale")
        self._bias, self._kneels = col("ecas_bias_fraction"), np.array([b.kneels for b in buses])
        self._speed_scale, self._offset_a = col("speed_scale"), col("current_offset_a")
        for name in ("_cabin_c", "_stop_t0", "_doors_from_s", "_doors_to_s", "_soc", "_passengers",
                     "_mass_kg", "_ecas_held", "_energy_j", "_loss_j"):
            setattr(self, name, np.array(getattr(self, name), copy=True))

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)  # its state arrays are its own, not views to link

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
        n = self.n_buses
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
