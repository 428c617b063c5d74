"""The on-line predictor of one bus: eqs. (1)-(15) fed step by step (section II)."""
from __future__ import annotations

import math
from collections import OrderedDict
from enum import IntFlag
from typing import NamedTuple, Optional

import numpy as np

from .energy import (_TINY_MPS, MAX_MASS_KG, MAX_SPEED_MPS, check_mass_kg, segment_energy_j,
                     segment_kinematics, triangle_time_s)
from . import _kernels
from . import _step_kernel as K
from .errors import InputError
from .loss import LossMap
from .matching import RouteTracker
from .params import GRAVITY_MPS2, BusParams
from .route import Route
from .tables import prediction_tables
from .velocity import VelocityProfile, envelope_after_sq, predict_velocity


class ECPFlag(IntFlag):
    """Conditions met by one update; several may hold at once."""

    NONE = 0
    BAD_GPS = 1          #: lon/lat missing or not finite: position held
    OFF_ROUTE = 2        #: fix too far from the route: position held
    JUMPED = 4           #: the tracker re-found the route ahead (e.g. after a teleport)
    BAD_SPEED = 8        #: speed missing, negative, not finite or > MAX_SPEED_MPS: last speed held
    BAD_POWER = 16       #: U or I not finite: last power held for the integral
    BAD_TIME = 32        #: time did not advance: no energy integrated
    MASS_UNREGISTERED = 64  #: no processed ECAS weight yet: raw or initial mass used
    BAD_MASS = 128       #: ECAS weight NaN, <= 0 or > MAX_MASS_KG: ignored, last mass held


class ECPEstimate(NamedTuple):
    """What the predictor reports after an update (SI units)."""

    time_s: float
    point_index: int           #: matched point I
    distance_m: float          #: travelled distance along the route from its start
    offset_m: float            #: distance of the fix from the route
    speed_mps: float           #: the speed used
    mass_kg: float             #: processed ECAS mass used
    energy_consumed_j: float   #: eq. (14)
    energy_remaining_j: float  #: eq. (13)
    energy_trip_j: float       #: eq. (15)
    time_remaining_s: float    #: predicted time to the end of the route, eq. (8), no dwell
    flag_bits: int             #: ECPFlag bits


#: The bus has arrived (E_remaining = 0, E_trip = E_consumed as in the paper) when its foot
#: point is this close to the route's end [m], or standing still this close (GPS noise).
_ARRIVED_M = K.ARRIVED_M
_ARRIVED_STANDING_M = K.ARRIVED_STANDING_M

#: Points of the route over which the state-dependent part of the profile is evaluated first.
_WINDOW = 24


def _row_field(index: int, cast):
    """A predictor attribute kept at ``index`` of its state row, read as ``cast``."""
    def get(self):
        return cast(self._st[index])

    def set_(self, value):
        self._st[index] = value
    return property(get, set_)


class OnlineECP:
    """On-line energy consumption prediction for one bus on one trip.

    Parameters
    ----------
    route : the trip's route, with lon/lat (or x/y for :meth:`update_xy`).
    params : vehicle model and prediction limits.
    initial_mass_kg : mass used until the first processed ECAS weight; None uses the raw
        ECAS value of the first update.
    tracker_options : keyword arguments of :class:`ecp.matching.RouteTracker`.

    Notes
    -----
    Per update: the fix is map-matched (tracking, eq. 1 on recovery); the consumed energy
    integrates the measured U I (eq. 14, trapezoidal); the processed ECAS mass registers only
    while standing still, not kneeled, pedal released, and is held otherwise; the remaining
    energy (13) is that of the profile (2)-(8) predicted from the matched point and speed;
    :math:`E_{trip} = E_{consumed} + E_{remaining}` (15).

    The remaining energy is evaluated without building the whole profile: beyond the first
    point where the measured speed's cone no longer binds, the profile equals the route's
    state-free profile (see :mod:`ecp.tables`), whose segment energies are summed once per
    mass and reused, so an update touches only the few points the bus's state influences.
    """

    def __init__(self, route: Route, params: BusParams = BusParams(), *,
                 initial_mass_kg: Optional[float] = None, **tracker_options) -> None:
        if initial_mass_kg is not None:
            check_mass_kg(initial_mass_kg, "OnlineECP.initial_mass_kg")
        self.route = route
        self.params = params
        self.tables = prediction_tables(route, params)
        self.tracker = RouteTracker(route, **tracker_options) if route.has_geometry else None
        self._free_speed = np.sqrt(self.tables.free_m2ps2)
        self._seg_grade = route.segment_grade()
        loss = params.loss
        self._kernel_loss = ((loss._cells,) + loss._grid_consts
                             if isinstance(loss, LossMap) else None)
        self._triangle_s = triangle_time_s(self.tables.seg_len_m, params.accel_limit_mps2,
                                           params.decel_limit_mps2)
        free_v, free_a, free_dt = segment_kinematics(self.tables.d_m, self._free_speed,
                                                     params.accel_limit_mps2,
                                                     params.decel_limit_mps2)
        self._free_kinematics = (free_v, free_a, free_dt, self.tables.seg_len_m,
                                 np.empty(0) if self._seg_grade is None else self._seg_grade)
        self._suffix_time = np.concatenate([np.cumsum(free_dt[::-1])[::-1], [0.0]])
        self._suffix_cache: "OrderedDict[float, tuple]" = OrderedDict()
        self._route_rows = self._pack_route()
        if self._kernel_loss is not None:  # the constant tail of the kernel's arguments
            self._kernel_consts = (params.aero_coef_kg_per_m, params.rolling_coef, GRAVITY_MPS2,
                                   params.aux_power_w) + self._kernel_loss
        self._free_rows = self._pack_free(free_v, free_a, free_dt)
        self._start_m = float(route.distance_m[0])  # constants of the trip, read every update
        self._last_point = route.n_points - 1
        self._end_m = float(route.distance_m[-1])
        self._tracker_options = dict(tracker_options)
        # The mutable state is one row of ecp._step_kernel's fields (the attributes below are
        # views of it): the compiled update writes it for one bus, ecp.fleet.FleetECP for
        # many buses in one call, with this row a row of its matrix.
        self._st = np.zeros(K.N_STATE)
        self._st[[K.S_MASS, K.S_SUF_MASS, K.T_PENDING]] = math.nan
        self.tracker = (RouteTracker(route, **tracker_options, state=self._st,
                                     state_offset=K.TRACKER_FIRST)
                        if route.has_geometry else None)
        self._mass = initial_mass_kg
        self._distance = self._start_m
        self._suf = np.zeros(route.n_points)  # the compiled update's suffix sums, one mass
        self._seg_rows = (self.tracker._seg.rows if self.tracker is not None
                          else np.zeros((7, 0)))
        self._c = self._pack_consts()
        #: the compiled update runs where the loss is a LossMap (update_xy), and for lon/lat
        #: fixes also needs the route's GPS fit where it has geometry (update)
        self._compiled_xy = self._kernel_loss is not None
        self._compiled_lonlat = self._compiled_xy and (
            self.tracker is None or route._gps_fit is not None)

    # ------------------------------------------------------------------ inputs
    def update(self, time_s: float, lon_deg: float, lat_deg: float, speed_mps: float,
               voltage_v: float, current_a: float, mass_ecas_kg: float, standstill: bool,
               kneeling: bool = False, pedal_pressed: bool = False) -> ECPEstimate:
        """Feed one sample of the bus's signals (GPS in lon/lat) and predict.

        Parameters
        ----------
        time_s : sample time [s].
        lon_deg, lat_deg : GPS fix [deg].
        speed_mps : vehicle speed v_v [m/s].
        voltage_v, current_a : traction-inverter DC voltage [V] and current [A].
        mass_ecas_kg : ECAS weight estimate [kg].
        standstill, kneeling, pedal_pressed : vehicle flags.
        """
        if self._compiled_lonlat:
            return self._step_compiled(time_s, lon_deg, lat_deg, True, speed_mps,
                                       voltage_v * current_a, mass_ecas_kg, standstill,
                                       kneeling, pedal_pressed)
        if math.isfinite(lon_deg) and math.isfinite(lat_deg) and self.tracker is not None:
            x, y = self.route.gps_to_xy(lon_deg, lat_deg)
        else:
            x = y = math.nan
        return self._step_python(time_s, x, y, speed_mps, voltage_v * current_a, mass_ecas_kg,
                                 standstill, kneeling, pedal_pressed, 0)

    def update_xy(self, time_s: float, x_m: float, y_m: float, speed_mps: float,
                  voltage_v: float, current_a: float, mass_ecas_kg: float, standstill: bool,
                  kneeling: bool = False, pedal_pressed: bool = False) -> ECPEstimate:
        """As :meth:`update`, with the position already in the route's x/y [m]."""
        if self._compiled_xy:
            return self._step_compiled(time_s, x_m, y_m, False, speed_mps, voltage_v * current_a,
                                       mass_ecas_kg, standstill, kneeling, pedal_pressed)
        return self._step_python(time_s, x_m, y_m, speed_mps, voltage_v * current_a,
                                 mass_ecas_kg, standstill, kneeling, pedal_pressed, 0)

    def _step_compiled(self, time_s, a, b, lonlat, speed, power, mass_ecas, standstill, kneeling,
                       pedal) -> ECPEstimate:
        """:meth:`_step_python` in one compiled call (ecp._step_kernel.step_one)."""
        # plain floats and bools: one compiled signature whatever numeric types come in
        err = K.step_one(self._st, self._c, self._route_rows, self._free_rows, self._seg_rows,
                         self._kernel_loss[0], self._suf, float(time_s), float(a), float(b),
                         lonlat, float(speed), float(power), float(mass_ecas), bool(standstill),
                         bool(kneeling), bool(pedal))
        if err:
            raise _no_mass_error(mass_ecas)
        return self.last

    def _step_python(self, time_s, x, y, speed, power, mass_ecas, standstill, kneeling, pedal,
                     flags):
        """One update in Python: the reference of the compiled one, and the path for a loss
        that is not a LossMap."""
        # eq. (14): trapezoidal integral of U I
        if not math.isfinite(power):
            flags |= ECPFlag.BAD_POWER
            power = self._last_power
        last_t = self._last_time
        dt = 0.0
        if last_t is not None:
            dt = time_s - last_t
            if not dt > 0.0:
                flags |= ECPFlag.BAD_TIME
                dt = 0.0
            else:
                self._energy_j += 0.5 * (power + self._last_power) * dt
        if dt > 0.0 or last_t is None:
            self._last_time = time_s
        self._last_power = power

        # processed ECAS weight (section III-A)
        mass_ok = 0.0 < mass_ecas <= MAX_MASS_KG  # False for NaN
        if not mass_ok:
            flags |= ECPFlag.BAD_MASS
        if standstill and not kneeling and not pedal and mass_ok:
            self._mass = float(mass_ecas)
            self._mass_registered = True
        elif not self._mass_registered:
            flags |= ECPFlag.MASS_UNREGISTERED
            if self._mass is None:
                if not mass_ok:
                    raise _no_mass_error(mass_ecas)
                self._mass = float(mass_ecas)

        if 0.0 <= speed <= MAX_SPEED_MPS:  # False for NaN
            self._speed = float(speed)
        else:
            flags |= ECPFlag.BAD_SPEED

        offset = 0.0
        if self.tracker is None or not (math.isfinite(x) and math.isfinite(y)):
            flags |= ECPFlag.BAD_GPS
        else:
            m = self.tracker.match(x, y, self._speed, dt if dt > 0 else 1.0)
            offset = m.offset_m
            if self.tracker.off_route:
                flags |= ECPFlag.OFF_ROUTE
            else:
                if self.tracker.jumped:
                    flags |= ECPFlag.JUMPED
                self._index, self._distance = m.index, m.distance_m
                to_go = self._end_m - m.distance_m
                if to_go <= _ARRIVED_M or (standstill and to_go <= _ARRIVED_STANDING_M):
                    self._index = self._last_point

        remaining, time_left = self.remaining(self._index, self._speed, self._mass)
        self.last = ECPEstimate(time_s, self._index, self._distance - self._start_m,
                                offset, self._speed, self._mass, self._energy_j, remaining,
                                self._energy_j + remaining, time_left, int(flags))
        return self.last

    # ------------------------------------------------------------------ outputs
    def predicted_profile(self) -> VelocityProfile:
        """The full predicted profile from the current matched point and speed."""
        return predict_velocity(self.route, self._index, self._speed, self.params)

    def remaining_energy_j(self, index: int, speed_mps: float, mass_kg: float) -> float:
        """E_remaining (13) from point ``index`` at ``speed_mps`` with ``mass_kg`` [J].

        Equal to ``remaining_energy_j(predict_velocity(...), mass_kg)`` (to rounding), but
        evaluates only the points where the profile depends on the bus's state.
        """
        return self.remaining(index, speed_mps, mass_kg)[0]

    def remaining(self, index: int, speed_mps: float, mass_kg: float) -> tuple[float, float]:
        """(E_remaining [J], predicted time to the end [s]) from a point, speed and mass."""
        if not (0.0 < mass_kg <= MAX_MASS_KG and 0.0 <= speed_mps <= MAX_SPEED_MPS):  # NaN fails
            check_mass_kg(mass_kg, "OnlineECP.remaining")
            raise InputError(f"OnlineECP.remaining: speed_mps must be finite and in "
                             f"[0, {MAX_SPEED_MPS:g}] m/s, got {speed_mps!r}")
        if index >= self._last_point:
            return 0.0, 0.0
        if self._kernel_loss is not None:
            index = int(index)
            return _kernels.remaining_energy_rows(
                self._route_rows, self._free_rows, self._kernel_suffix(mass_kg, index),
                self._seg_grade is None, float(mass_kg), self.tables.accel2_mps2, index,
                float(speed_mps), self.params.effective_mass_factor * mass_kg,
                *self._kernel_consts)
        suffix, roll_n = self._mass_terms(mass_kg)
        return self._remaining_numpy(index, speed_mps, mass_kg, suffix, roll_n)

    def _remaining_numpy(self, index, speed_mps, mass_kg, suffix, roll_n) -> tuple[float, float]:
        """The same with numpy, for any loss callable."""
        t = self.tables
        stop = int(t.next_stop[index])
        end = min(index + _WINDOW, stop)
        v2 = speed_mps * speed_mps
        while True:
            env = envelope_after_sq(t, index, end)
            # Once both the measured speed's cone and the state-free forward cone from I lie
            # above the envelope after I, they stay above it (the envelope rises no faster
            # than 2 a_acc): from there on the profile is the state-free one.
            base = t.accel2_mps2 * (t.d_m[index + 1:end + 1] - t.d_m[index])
            merged = (min(v2, float(t.forward_m2ps2[index])) + base) >= env
            if merged.any():
                j = index + 1 + int(np.argmax(merged))
                break
            if end == stop:  # unreachable: the envelope is 0 at a stop, so it merges there
                j = stop
                break
            end = stop
        u = np.maximum(np.minimum(v2 + base[:j - index], env[:j - index]), 0.0)
        speeds = np.empty(j - index + 1)
        speeds[0] = speed_mps
        speeds[1:] = np.sqrt(u)
        p = self.params
        v0, v1 = speeds[:-1], speeds[1:]
        dd = t.seg_len_m[index:j]
        dt = np.minimum(2.0 * dd / np.maximum(v0 + v1, _TINY_MPS), self._triangle_s[index:j])
        vs = dd / dt
        force = (p.effective_mass_factor * mass_kg) * ((v1 - v0) / dt) \
            + p.aero_coef_kg_per_m * vs * vs + roll_n[index:j]
        dt_sum = float(dt.sum())
        head = float(np.dot(force, dd) + np.dot(p.loss(vs, force), dt)) + p.aux_power_w * dt_sum
        return head + float(suffix[j]), dt_sum + float(self._suffix_time[j])

    def _mass_terms(self, mass_kg: float):
        """Suffix sums of the state-free profile's segment energies, and the per-segment
        rolling (plus grade) force, for one mass; cached because the mass only changes at
        stops (the numpy path; the compiled one keeps only the sums,
        :meth:`_kernel_suffix`)."""
        hit = self._suffix_cache.get(mass_kg)
        if hit is not None:
            return hit
        t = self.tables
        e = segment_energy_j(t.d_m, self._free_speed, mass_kg, self.params, self._seg_grade)
        suffix = np.concatenate([np.cumsum(e[::-1])[::-1], [0.0]])
        g = self._seg_grade
        if g is None:
            roll = np.full(e.size, self.params.rolling_coef * mass_kg * GRAVITY_MPS2)
        else:
            roll = mass_kg * GRAVITY_MPS2 * (self.params.rolling_coef + g) / np.sqrt(1.0 + g * g)
        hit = (suffix, roll)
        self._remember(mass_kg, hit)
        return hit

    def _kernel_suffix(self, mass_kg: float, lo: int) -> np.ndarray:
        """The suffix sums of the state-free profile's segment energies for one mass [J]
        (n, the last 0), filled from point ``lo`` on; the cache holds
        ``[suffix, filled_from]``.

        A stopped bus registers a new (noisy) ECAS weight every step, and the sum from its
        point to the route's end is all an update reads, so the rest is left until a point
        before asks (the sum runs from the end backwards: extending it gives the same bits
        as filling it in one pass)."""
        hit = self._suffix_cache.get(mass_kg)
        n = self._free_rows.shape[1]  # segments
        lo = min(max(lo, 0), n)
        if hit is None:
            suffix = np.empty(n + 1)
            suffix[n] = 0.0
            hit = [suffix, n]
            self._remember(mass_kg, hit)
        if lo < hit[1]:
            p = self.params
            _kernels.free_suffix_fill(hit[0], lo, hit[1], self._free_rows, self._seg_grade is None,
                                      float(mass_kg), p.effective_mass_factor, p.rolling_coef,
                                      GRAVITY_MPS2, p.aux_power_w, *self._kernel_loss)
            hit[1] = lo
        return hit[0]

    def _pack_route(self) -> np.ndarray:
        """The route's tables that :func:`ecp._kernels.remaining_energy_rows` reads, as
        the rows of one (7, n) array (per-segment rows padded with a trailing 0)."""
        t = self.tables
        rows = np.zeros((7, t.d_m.size))
        for r, values in ((_kernels.ROUTE_D, t.d_m), (_kernels.ROUTE_SEG_LEN, t.seg_len_m),
                          (_kernels.ROUTE_Q, t.q_m2ps2), (_kernels.ROUTE_BACKWARD, t.backward_m2ps2),
                          (_kernels.ROUTE_FORWARD, t.forward_m2ps2),
                          (_kernels.ROUTE_TRIANGLE, self._triangle_s),
                          (_kernels.ROUTE_SUFFIX_TIME, self._suffix_time)):
            rows[r, :values.size] = values
        return rows

    def _pack_free(self, free_v, free_a, free_dt) -> np.ndarray:
        """The state-free profile's per-segment terms that do not depend on the mass, as the
        rows of one (7, segments) array for :func:`ecp._kernels.free_suffix_fill` (the same
        expressions as in :func:`ecp._kernels.free_suffix`)."""
        rows = np.zeros((7, free_v.size))
        rows[_kernels.FREE_V] = free_v
        rows[_kernels.FREE_ACCEL] = free_a
        rows[_kernels.FREE_DT] = free_dt
        rows[_kernels.FREE_AERO_V2] = self.params.aero_coef_kg_per_m * free_v * free_v
        g = self._seg_grade
        if g is not None:
            rows[_kernels.FREE_CR_GRADE] = self.params.rolling_coef + g
            rows[_kernels.FREE_SEC] = np.sqrt(1.0 + g * g)
            rows[_kernels.FREE_INV_SEC] = 1.0 / rows[_kernels.FREE_SEC]
        return rows

    def _remember(self, mass_kg: float, hit: tuple) -> None:
        self._suffix_cache[mass_kg] = hit
        if len(self._suffix_cache) > 8:
            self._suffix_cache.popitem(last=False)

    @property
    def energy_consumed_j(self) -> float:
        return self._energy_j

    @property
    def free_speed_mps(self) -> np.ndarray:
        """Speed of the route's state-free profile at each point [m/s] (read-only view)."""
        view = self._free_speed.view()
        view.flags.writeable = False
        return view

    def free_suffix_energy_j(self, mass_kg: float) -> np.ndarray:
        """Energy of the state-free profile from each point to the end at ``mass_kg`` [J]
        (suffix sums, one trailing 0; read-only view of the cached table)."""
        mass_kg = float(mass_kg)
        suffix = (self._kernel_suffix(mass_kg, 0) if self._kernel_loss is not None
                  else self._mass_terms(mass_kg)[0])
        view = suffix.view()
        view.flags.writeable = False
        return view

    def with_params(self, params: BusParams, *, mass_factor: float = 1.0) -> "OnlineECP":
        """A predictor with new parameters that continues this one's trip.

        The prediction tables are rebuilt for ``params``; the state is carried over: the
        consumed-energy integral, the last time and power, speed, matched point, the tracker
        (copied, so this object stays usable) and the held mass, multiplied by
        ``mass_factor`` (a caller that scales the ECAS mass it feeds rescales the held one
        with it). ``.last`` is kept until the next update.

        Parameters
        ----------
        params : the new vehicle model and prediction limits.
        mass_factor : factor on the held mass [-], finite and > 0.
        """
        if not isinstance(params, BusParams):
            raise InputError("OnlineECP.with_params.params: must be a BusParams")
        if not (isinstance(mass_factor, (int, float)) and math.isfinite(mass_factor)
                and mass_factor > 0):
            raise InputError(f"OnlineECP.with_params.mass_factor: must be finite and > 0, "
                             f"got {mass_factor!r}")
        new = OnlineECP(self.route, params, **self._tracker_options)
        suffix = new._st[[K.S_SUF_MASS, K.S_SUF_FROM]]  # the suffix sums are the new params'
        new._st[:] = self._st
        new._st[[K.S_SUF_MASS, K.S_SUF_FROM]] = suffix
        new._mass = None if self._mass is None else self._mass * float(mass_factor)
        return new

    # ------------------------------------------------------------------ the state row
    def _bind_state(self, row: np.ndarray) -> None:
        """Keep the state in ``row`` from now on (its values must already be this
        predictor's): a row of :class:`ecp.fleet.FleetECP`'s matrix, or a copy of one."""
        self._st = row
        if self.tracker is not None:
            self.tracker._s = row

    def _pack_consts(self) -> np.ndarray:
        """The constant row of ecp._step_kernel (the route, vehicle, tracker, loss grid and
        GPS fit) that the compiled update reads."""
        c = np.zeros(K.N_CONST)
        p, tr = self.params, self.tracker
        c[K.C_HAS_TRACKER] = tr is not None
        c[K.C_FLAT] = self._seg_grade is None
        c[K.C_START_M], c[K.C_END_M], c[K.C_LAST_POINT] = self._start_m, self._end_m, self._last_point
        c[K.C_ACCEL2] = self.tables.accel2_mps2
        c[K.C_MEFF_FACTOR], c[K.C_AERO] = p.effective_mass_factor, p.aero_coef_kg_per_m
        c[K.C_ROLLING], c[K.C_GRAVITY], c[K.C_AUX_W] = p.rolling_coef, GRAVITY_MPS2, p.aux_power_w
        if tr is not None:
            c[K.C_GPS_NOISE_M], c[K.C_OFF_ROUTE_M] = tr.gps_noise_m, tr.off_route_m
            c[K.C_OFF_ROUTE2] = tr.off_route_m ** 2
            c[K.C_LOOKAHEAD_M], c[K.C_WEIGHT] = tr.lookahead_m, tr.ALONG_TRACK_WEIGHT
            c[K.C_CONFIRM] = tr.CONFIRM_FIXES
        if self._kernel_loss is not None:
            c[K.C_V0:K.C_NF1 + 1] = self._kernel_loss[1:]
        fit = self.route._gps_fit
        if fit is not None:
            c_lon, c_lat, s_lon, s_lat, cx, cy = fit._coef
            c[K.C_HAS_GPS] = 1.0
            c[K.C_LON0], c[K.C_LAT0], c[K.C_SLON], c[K.C_SLAT] = c_lon, c_lat, s_lon, s_lat
            c[K.C_CX:K.C_CX + 10], c[K.C_CY:K.C_CY + 10] = cx, cy
        return c

    # the state's fields as the reference path reads them (None as nan)
    _energy_j = _row_field(K.S_ENERGY, float)
    _last_power = _row_field(K.S_LAST_POWER, float)
    _speed = _row_field(K.S_SPEED, float)
    _index = _row_field(K.S_INDEX, int)
    _distance = _row_field(K.S_DISTANCE, float)
    _mass_registered = _row_field(K.S_MASS_REG, bool)

    @property
    def _last_time(self) -> Optional[float]:
        return float(self._st[K.S_LAST_TIME]) if self._st[K.S_HAS_LAST_TIME] else None

    @_last_time.setter
    def _last_time(self, value: Optional[float]) -> None:
        self._st[K.S_HAS_LAST_TIME] = value is not None
        self._st[K.S_LAST_TIME] = 0.0 if value is None else value

    @property
    def _mass(self) -> Optional[float]:
        v = float(self._st[K.S_MASS])
        return None if math.isnan(v) else v

    @_mass.setter
    def _mass(self, value: Optional[float]) -> None:
        self._st[K.S_MASS] = math.nan if value is None else value

    @property
    def last(self) -> Optional[ECPEstimate]:
        """The estimate of the latest update (None before the first)."""
        st = self._st
        if not st[K.O_HAS]:
            return None
        t, i, d, off, v, m, e, rem, trip, left, bits = st[K.O_TIME:K.O_FLAGS + 1].tolist()
        return ECPEstimate(t, int(i), d, off, v, m, e, rem, trip, left, int(bits))

    @last.setter
    def last(self, est: Optional[ECPEstimate]) -> None:
        st = self._st
        st[K.O_HAS] = est is not None
        if est is not None:
            st[K.O_TIME:K.O_FLAGS + 1] = est


def _no_mass_error(mass_ecas) -> InputError:
    return InputError(f"OnlineECP: no usable mass yet (ECAS weight {mass_ecas!r} not "
                      f"in (0, {MAX_MASS_KG:g}] kg and no initial_mass_kg given)")
