"""The plant's per-step physics for the whole fleet in one compiled call (numba).

At 24 buses :meth:`Plant.step` was dozens of numpy calls on 24-element arrays, all per-call
overhead (about 2.3 ms a step; issue 15 part 1). :func:`fleet_step` does the same work in one
pass per bus. It is the numpy statement of :mod:`.powertrain`, :mod:`.cabin`, :mod:`.battery`
and :mod:`.sensors` operation by operation, in the same order and association, so that its
results are the same bits (``tests/scenarios/plant/test_fleet_step.py`` holds it to
:class:`~scenarios.plant.reference.NumpyPlant`, the numpy step it replaced). Those modules
remain the reference API.

Two things stay in numpy, in :meth:`Plant.step`: the slope's ``tan`` and ``arctan`` (numpy's
SIMD versions differ from the C library's, which numba calls, by one ulp on about 0.5 % of
arguments; ``cos`` and ``sin`` follow them there to keep every transcendental on one side),
and the user's projection ``xy_to_lonlat``. ``sqrt`` and ``hypot`` are correctly rounded or
the same C function on both sides.

``min``/``max`` are :func:`_np_min`/:func:`_np_max`: numpy's ``minimum``/``maximum`` return the
second operand of two equal values (``-0.0`` against ``0.0``), Python's the first.

The arrays are packed (rows of per-bus constants, fleet constants, state), because numba's
dispatch costs per argument; the row names are the module's constants below.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .sensors import NOISE_CHANNELS

G_MPS2 = 9.81  # as scenarios.plant.powertrain.G_MPS2
CP_AIR_J_PER_KG_K = 1005.0  # as scenarios.plant.cabin.CP_AIR_J_PER_KG_K

#: rows of the per-bus constants (``bus``), built by :meth:`Plant._pack`
(B_ROLL, B_ROLL_SPEED, B_AERO, B_WIND_X, B_WIND_Y, B_AMBIENT, B_AUX_BASE, B_HVAC_SCALE,
 B_COP_HEAT, B_ECAS_BIAS, B_KNEELS, B_SPEED_SCALE, B_OFFSET, B_INERTIA, B_RADIUS, B_RATIO,
 B_GEAR_EFF, B_DRAG_SHAFT, B_RATIO_EFF, B_T_PEAK, B_P_PEAK, B_T_REGEN, B_P_REGEN, B_BASE_SPEED,
 B_COPPER, B_FW2, B_HYST, B_EDDY, B_FRICTION, B_SWITCHING, B_INV_STANDBY) = range(31)
N_BUS_ROWS = 31

#: entries of the fleet constants (``fleet``)
(F_BLEND_START, F_BLEND_RANGE, F_HARD_LOSS, F_FADE_LOW, F_FADE_RANGE, F_LIMITS,
 F_FRESH_AIR, F_DOOR_AIR, F_PAX_HEAT, F_UA, F_HEAT_CAP_J, F_HEAT_SET, F_COOL_SET, F_CTRL_TIME,
 F_HEATING_W, F_COOLING_W, F_COP_COOL,
 F_CELLS, F_R_TEMP, F_LOW_GAIN, F_LOW_THR, F_MAX_DIS, F_MAX_CHG, F_CV_RANGE, F_CAPACITY_AS,
 F_STANDSTILL, F_PEDAL, F_ECAS_GAIN, F_KNEEL_FRAC, F_ECAS_NOISE, F_GPS_STD, F_GPS_P,
 F_GPS_OUT_STD, F_SPEED_STD, F_VOLT_STD, F_CURR_STD, F_AT_BATTERY) = range(37)
N_FLEET = 37

#: rows of the state (``state``), updated in place; the plant's attributes are views of them
(S_SOC, S_MASS, S_CABIN, S_ECAS_HELD, S_ENERGY, S_LOSS, S_HEAD_X, S_HEAD_Y, S_LAST_X, S_LAST_Y,
 S_STOP_T0, S_DOORS_FROM, S_DOORS_TO) = range(13)
N_STATE = 13

#: rows of the float outputs
(O_GPS_X, O_GPS_Y, O_SPEED, O_ECAS_RAW, O_ECAS_HELD, O_HV_V_SENSED, O_HV_I_SENSED, O_POWER,
 O_VOLTAGE, O_CURRENT, O_OCV, O_TRACTION, O_FORCE, O_AUX, O_FRICTION, O_MASS, O_SOC, O_STEP_E,
 O_ENERGY, O_LOSS, O_GPS_ERROR, O_CABIN, O_REQUEST, O_V_MEAN) = range(24)
N_OUT = 24

#: rows of the boolean outputs
(OB_STANDSTILL, OB_KNEELING, OB_PEDAL, OB_OUTLIER, OB_LIMITED, OB_OVER, OB_DOORS) = range(7)
N_OUT_BOOL = 7

#: columns of a step's noise (``NoiseStreams.next_row``)
(N_GPS_X, N_GPS_Y, N_OUTLIER_U, N_OUTLIER_X, N_OUTLIER_Y, N_SPEED, N_ECAS, N_VOLTAGE,
 N_CURRENT) = range(9)
assert NOISE_CHANNELS == ("gps_x", "gps_y", "gps_outlier_u", "gps_outlier_x", "gps_outlier_y",
                          "speed", "ecas", "voltage", "current")

#: status of :func:`fleet_step` (nothing of the battery or sensors is touched unless OK)
OK, BAD_POWER, BAD_SOC = 0, 1, 2


@njit(cache=True, nogil=True, inline="always")
def _np_max(a, b):
    """numpy's ``maximum`` for non-NaN values (the second of two equal ones)."""
    return a if a > b else b


@njit(cache=True, nogil=True, inline="always")
def _np_min(a, b):
    """numpy's ``minimum`` for non-NaN values (the second of two equal ones)."""
    return a if a < b else b


@njit(cache=True, nogil=True, inline="always")
def _clip01(x):
    """numpy's ``clip(x, 0.0, 1.0)``."""
    return _np_min(_np_max(x, 0.0), 1.0)


@njit(cache=True, nogil=True)
def motor_loss_w(bus, i, torque_nm, speed_radps):
    """:func:`~scenarios.plant.powertrain.motor_loss_w` of bus ``i`` [W]."""
    n = abs(speed_radps) / bus[B_BASE_SPEED, i]
    tau = abs(torque_nm) / bus[B_T_PEAK, i]
    n_safe = _np_max(n, 1e-9)
    i_d = bus[B_FW2, i] * _np_max(0.0, 1.0 - 1.0 / n_safe)
    i2 = tau * tau + i_d * i_d
    psi = _np_min(1.0, 1.0 / n_safe)
    frac = (bus[B_COPPER, i] * i2
            + (bus[B_HYST, i] * n + bus[B_EDDY, i] * n * n) * psi * psi
            + bus[B_FRICTION, i] * n * n + bus[B_SWITCHING, i] * math.sqrt(i2))
    return bus[B_P_PEAK, i] * frac + bus[B_INV_STANDBY, i]


@njit(cache=True, nogil=True)
def _braking_torque_nm(bus, fleet, i, a, v, force, omega, omega_safe):
    """The electric share of a braking wheel force as shaft torque [N m] (< 0: generating),
    within the regeneration torque and DC power limits (``traction_power``'s ``t_braking``)."""
    r, ratio, drag = bus[B_RADIUS, i], bus[B_RATIO, i], bus[B_DRAG_SHAFT, i]
    ramp = _clip01((-a - fleet[F_BLEND_START]) / fleet[F_BLEND_RANGE])
    share = (1.0 - fleet[F_HARD_LOSS] * ramp) * _clip01((v - fleet[F_FADE_LOW]) / fleet[F_FADE_RANGE])
    t_braking = share * force * r * bus[B_GEAR_EFF, i] / ratio + drag
    if fleet[F_LIMITS] != 0.0:
        t_braking = _np_max(t_braking, -bus[B_T_REGEN, i])
        # the regeneration DC power limit, on the same fixed-point passes as the numpy statement
        t_dc = -bus[B_P_REGEN, i] / omega_safe
        for _ in range(3):
            t_dc = -(bus[B_P_REGEN, i] + motor_loss_w(bus, i, t_dc, omega)) / omega_safe
        t_braking = _np_max(t_braking, _np_min(t_dc, 0.0))
    return t_braking


@njit(cache=True, nogil=True)
def traction(bus, fleet, i, a, v, mass_kg, road_n):
    """:func:`~scenarios.plant.powertrain.traction_power` of bus ``i``: (wheel force [N],
    DC power [W], friction brake power [W], over the motoring limits)."""
    moving = v > 0.0
    force = (mass_kg + bus[B_INERTIA, i]) * a + road_n if moving else 0.0
    r, ratio = bus[B_RADIUS, i], bus[B_RATIO, i]
    omega = ratio * v / r
    drag = bus[B_DRAG_SHAFT, i]
    t_motoring = force * r / bus[B_RATIO_EFF, i] + drag
    omega_safe = _np_max(omega, 1e-9)
    t_limit = _np_min(bus[B_T_PEAK, i], bus[B_P_PEAK, i] / omega_safe)
    over = moving and force > 0 and t_motoring > t_limit * (1 + 1e-9)
    if not moving:
        torque = 0.0
    elif force > 0:
        torque = t_motoring
    else:  # only here is the braking torque used: the numpy statement computes it everywhere
        torque = _np_min(_braking_torque_nm(bus, fleet, i, a, v, force, omega, omega_safe), drag)
    dc = torque * omega + motor_loss_w(bus, i, torque, omega) if moving else 0.0
    wheel_braking_w = _np_max(-force * v, 0.0)
    motor_wheel_w = _np_max(-(torque - drag) * omega / bus[B_GEAR_EFF, i], 0.0)
    friction = _np_max(wheel_braking_w - motor_wheel_w, 0.0) if force < 0 else 0.0
    return force, dc, friction, over


@njit(cache=True, nogil=True)
def cabin(bus, fleet, i, cabin_c, passengers, doors, dt_s, on):
    """:func:`~scenarios.plant.cabin.cabin_step` of bus ``i``: (new cabin temperature [C],
    HVAC electric power [W])."""
    amb = bus[B_AMBIENT, i]
    m_dot = fleet[F_FRESH_AIR] + (fleet[F_DOOR_AIR] if doors else 0.0)
    q0 = float(passengers) * fleet[F_PAX_HEAT] - (fleet[F_UA] + m_dot * CP_AIR_J_PER_KG_K) * (cabin_c - amb)
    c, ctrl = fleet[F_HEAT_CAP_J], fleet[F_CTRL_TIME]
    want_heat = _np_max(c * (fleet[F_HEAT_SET] - cabin_c) / ctrl - q0, 0.0)
    want_cool = _np_max(c * (cabin_c - fleet[F_COOL_SET]) / ctrl + q0, 0.0)
    heat = _np_min(want_heat, fleet[F_HEATING_W]) if cabin_c < fleet[F_COOL_SET] else 0.0
    cool = _np_min(want_cool, fleet[F_COOLING_W]) if cabin_c > fleet[F_HEAT_SET] else 0.0
    if not on:
        heat, cool = 0.0, 0.0
    t_new = cabin_c + dt_s * (heat - cool + q0) / c
    return t_new, bus[B_HVAC_SCALE, i] * (heat / bus[B_COP_HEAT, i] + cool / fleet[F_COP_COOL])


@njit(cache=True, nogil=True)
def _interp(x, curve):
    """numpy's ``interp(x, curve[0], curve[1])`` with the slopes ``curve[2]`` (finite x)."""
    xp, fp = curve[0], curve[1]
    m = xp.size
    if x > xp[m - 1]:
        return fp[m - 1]
    if x < xp[0]:
        return fp[0]
    j = np.searchsorted(xp, x, side="right") - 1  # xp[j] <= x < xp[j + 1]
    if j == m - 1 or xp[j] == x:
        return fp[j]
    return curve[2, j] * (x - xp[j]) + fp[j]


@njit(cache=True, nogil=True)
def _ocv_and_resistance(fleet, curve, soc):
    """``BatteryParams.ocv_v`` [V] and ``BatteryParams.resistance`` [Ohm] at ``soc``."""
    low = _clip01((fleet[F_LOW_THR] - soc) / fleet[F_LOW_THR])
    return fleet[F_CELLS] * _interp(soc, curve), fleet[F_R_TEMP] * (1.0 + fleet[F_LOW_GAIN] * low)


@njit(cache=True, nogil=True)
def _limited_current(fleet, soc, ocv, res, power):
    """``battery._limit_power`` then ``current_from_power`` [A]."""
    deliverable = _np_min(fleet[F_MAX_DIS], ocv * ocv / (4.0 * _np_max(res, 1e-300)) if res > 0 else np.inf)
    deliverable = deliverable * (1.0 - 1e-12)
    accept = fleet[F_MAX_CHG] * _clip01((1.0 - soc) / fleet[F_CV_RANGE])
    p = _np_min(_np_max(power, -accept), deliverable)
    disc = _np_max(ocv * ocv - 4.0 * res * p, 0.0)
    return 2.0 * p / (ocv + math.sqrt(disc))


@njit(cache=True, nogil=True)
def battery(fleet, curve, s0, p_req, dt_s):
    """:func:`~scenarios.plant.battery.battery_step` of one pack: (soc, current [A], terminal
    voltage [V], OCV [V], power [W], internal loss [W], power limited)."""
    q = fleet[F_CAPACITY_AS]
    ocv0, r0 = _ocv_and_resistance(fleet, curve, s0)
    i0 = _limited_current(fleet, s0, ocv0, r0, p_req)
    s_mid = _clip01(s0 - 0.5 * i0 * dt_s / q)
    ocv, res = _ocv_and_resistance(fleet, curve, s_mid)
    current = _limited_current(fleet, s_mid, ocv, res, p_req)
    current = _np_min(_np_max(current, (s0 - 1.0) * q / dt_s), s0 * q / dt_s)
    s1 = _clip01(s0 - current * dt_s / q)
    u = ocv - res * current
    p_out = u * current
    limited = abs(p_out - p_req) > 1e-6 + 1e-9 * abs(p_req)
    return s1, current, u, ocv, p_out, res * current * current, limited


@njit(cache=True, nogil=True)
def _head_wind(bus, state, i, x, y, has_last):
    """``Plant._head_wind`` of bus ``i`` [m/s]; updates its heading and last position."""
    if has_last:
        dx, dy = x - state[S_LAST_X, i], y - state[S_LAST_Y, i]
        dist = math.hypot(dx, dy)
        if dist > 0.5 and dist < 200.0:  # a jump: a new trip placed elsewhere
            state[S_HEAD_X, i], state[S_HEAD_Y, i] = dx / dist, dy / dist
        if dist > 0.5:
            state[S_LAST_X, i], state[S_LAST_Y, i] = x, y
    else:
        state[S_LAST_X, i], state[S_LAST_Y, i] = x, y
    return -(state[S_HEAD_X, i] * bus[B_WIND_X, i] + state[S_HEAD_Y, i] * bus[B_WIND_Y, i])


@njit(cache=True, nogil=True)
def _doors(state, i, at_stop, doors_open, standstill, t_new_s):
    """``Plant._doors`` of bus ``i``: the stop's door cycle, else SUMO's flag."""
    t0 = state[S_STOP_T0, i]
    in_cycle = math.isfinite(t0) and at_stop
    since = t_new_s - (t0 if in_cycle else 0.0)
    if not at_stop:
        state[S_STOP_T0, i] = np.nan  # the bus left: the cycle is over
    if in_cycle:
        return since > state[S_DOORS_FROM, i] and since <= state[S_DOORS_TO, i] and standstill
    return doors_open and at_stop and standstill


@njit(cache=True, nogil=True)
def _drive(bus, fleet, state, passengers, speed, accel, x, y, trig, charger, at_stop,
           doors_open, aux_off, dt_s, t_new_s, standby_w, has_last, out, out_b):
    """First pass: road load, traction, doors and cabin, and the power asked of the pack."""
    for i in range(speed.size):
        a = accel[i]
        v_mean = _np_max(speed[i] - 0.5 * a * dt_s, 0.0)
        cos_t, sin_t = trig[1, i], trig[2, i]
        rel = v_mean + _head_wind(bus, state, i, x[i], y[i], has_last)
        mass = state[S_MASS, i]
        road = 0.0
        if v_mean > 0.0:  # a standing bus has no rolling or aerodynamic load
            roll = bus[B_ROLL, i] * (1.0 + v_mean / bus[B_ROLL_SPEED, i]) * cos_t
            road = mass * G_MPS2 * (roll + sin_t) + bus[B_AERO, i] * rel * abs(rel)
        force, p_trac, friction, over = traction(bus, fleet, i, a, v_mean, mass, road)
        standstill = speed[i] < fleet[F_STANDSTILL]
        doors = _doors(state, i, at_stop[i], doors_open[i], standstill, t_new_s)
        off = aux_off[i]
        state[S_CABIN, i], hvac_w = cabin(bus, fleet, i, state[S_CABIN, i], passengers[i], doors,
                                          dt_s, not off)
        base = bus[B_AUX_BASE, i]
        aux_w = hvac_w + (_np_min(standby_w, base) if off else base)
        out[O_FORCE, i], out[O_TRACTION, i], out[O_FRICTION, i] = force, p_trac, friction
        out[O_AUX, i], out[O_REQUEST, i] = aux_w, p_trac + aux_w - charger[i]
        out[O_V_MEAN, i] = v_mean
        out_b[OB_OVER, i], out_b[OB_STANDSTILL, i], out_b[OB_DOORS, i] = over, standstill, doors


@njit(cache=True, nogil=True)
def _store(fleet, curve, state, speed, accel, x, y, noise, dt_s, bus, out, out_b):
    """Second pass: the pack, the refused regeneration, the energies and the sensors."""
    for i in range(speed.size):
        request, p_trac = out[O_REQUEST, i], out[O_TRACTION, i]
        soc, current, u, ocv, p_out, loss_w, limited = battery(fleet, curve, state[S_SOC, i],
                                                               request, dt_s)
        # Regeneration the pack refuses (full or cold) goes to the friction brakes too.
        refused = _np_min(p_out - request, _np_max(-p_trac, 0.0)) if limited and request < 0 else 0.0
        p_trac = p_trac + refused
        out[O_TRACTION, i], out[O_FRICTION, i] = p_trac, out[O_FRICTION, i] + refused
        state[S_SOC, i] = soc
        step_e = p_out * dt_s
        state[S_ENERGY, i] = state[S_ENERGY, i] + step_e
        state[S_LOSS, i] = state[S_LOSS, i] + loss_w * dt_s
        out[O_POWER, i], out[O_VOLTAGE, i], out[O_CURRENT, i], out[O_OCV, i] = p_out, u, current, ocv
        out[O_STEP_E, i], out[O_SOC, i] = step_e, soc
        out[O_ENERGY, i], out[O_LOSS, i] = state[S_ENERGY, i], state[S_LOSS, i]
        out_b[OB_LIMITED, i] = limited
        _sense(fleet, bus, state, i, speed[i], accel[i], x[i], y[i], noise, u, current, p_trac,
               out, out_b)


@njit(cache=True, nogil=True)
def _sense(fleet, bus, state, i, v, a, x, y, noise, u, current, p_trac, out, out_b):
    """The sensors of bus ``i`` (:mod:`~scenarios.plant.sensors`)."""
    standstill, doors = out_b[OB_STANDSTILL, i], out_b[OB_DOORS, i]
    pedal = out[O_FORCE, i] * out[O_V_MEAN, i] > fleet[F_PEDAL]  # the wheel power
    kneeling = bus[B_KNEELS, i] != 0.0 and doors and standstill
    mass = state[S_MASS, i]
    rel = (bus[B_ECAS_BIAS, i] + fleet[F_ECAS_GAIN] * a + (fleet[F_KNEEL_FRAC] if kneeling else 0.0)
           + fleet[F_ECAS_NOISE] * noise[i, N_ECAS])
    raw = mass * (1.0 + rel)
    if standstill and not kneeling and not pedal:
        state[S_ECAS_HELD, i] = raw
    outlier = noise[i, N_OUTLIER_U] < fleet[F_GPS_P]
    std, o_std = fleet[F_GPS_STD], fleet[F_GPS_OUT_STD]
    gx = x + std * noise[i, N_GPS_X] + (o_std * noise[i, N_OUTLIER_X] if outlier else 0.0)
    gy = y + std * noise[i, N_GPS_Y] + (o_std * noise[i, N_OUTLIER_Y] if outlier else 0.0)
    sensed_i = current if fleet[F_AT_BATTERY] != 0.0 else p_trac / u
    out[O_GPS_X, i], out[O_GPS_Y, i], out[O_GPS_ERROR, i] = gx, gy, math.hypot(gx - x, gy - y)
    out[O_SPEED, i] = _np_max(v * bus[B_SPEED_SCALE, i] + fleet[F_SPEED_STD] * noise[i, N_SPEED], 0.0) \
        if v > 0.0 else 0.0
    out[O_ECAS_RAW, i], out[O_ECAS_HELD, i], out[O_MASS, i] = raw, state[S_ECAS_HELD, i], mass
    out[O_HV_V_SENSED, i] = u + fleet[F_VOLT_STD] * noise[i, N_VOLTAGE]
    out[O_HV_I_SENSED, i] = sensed_i + bus[B_OFFSET, i] + fleet[F_CURR_STD] * noise[i, N_CURRENT]
    out[O_CABIN, i] = state[S_CABIN, i]
    out_b[OB_PEDAL, i], out_b[OB_KNEELING, i], out_b[OB_OUTLIER, i] = pedal, kneeling, outlier


@njit(cache=True, nogil=True)
def fleet_step(bus, fleet, curve, state, passengers, speed, accel, x, y, trig, charger,
               at_stop, doors_open, aux_off, noise, dt_s, t_new_s, standby_w, has_last):
    """One plant step of all buses: (status, float outputs (N_OUT, n), bool outputs).

    ``trig`` rows 1 and 2 hold ``cos`` and ``sin`` of the slope angle ``arctan(tan(slope))``
    (numpy's, see the module docstring); ``state`` is updated in place. A status other than
    ``OK`` leaves the pack, energies and sensors untouched (as ``battery_step``'s checks did).
    """
    n = speed.size
    out = np.empty((N_OUT, n))
    out_b = np.empty((N_OUT_BOOL, n), dtype=np.bool_)
    _drive(bus, fleet, state, passengers, speed, accel, x, y, trig, charger, at_stop,
           doors_open, aux_off, dt_s, t_new_s, standby_w, has_last, out, out_b)
    for i in range(n):  # battery_step's checks, in its order
        if not math.isfinite(out[O_REQUEST, i]):
            return BAD_POWER, out, out_b
    for i in range(n):
        if not (state[S_SOC, i] >= 0.0 and state[S_SOC, i] <= 1.0):
            return BAD_SOC, out, out_b
    _store(fleet, curve, state, speed, accel, x, y, noise, dt_s, bus, out, out_b)
    return OK, out, out_b
