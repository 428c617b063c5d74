"""One compiled on-line ECP update, for one bus or for a whole fleet in one call (numba).

:meth:`ecp.online.OnlineECP._step_python` is the reference: the GPS projection, eq. (14)'s
integral, the processed ECAS mass, the speed, the tracking map matcher
(:class:`ecp.matching.RouteTracker`) and the remaining energy, in the same floating-point
operations in the same order, so both give the same bits (``tests/ecp/test_fleet.py``
holds them to it). A bus's mutable state is one row of :data:`N_STATE` floats (the
predictor's attributes are views of it), its constants one row of :data:`N_CONST`, so a
fleet is two matrices and one call per step: no Python runs per bus.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._kernels import free_suffix_fill, remaining_energy_rows, track_rows
from .energy import MAX_MASS_KG, MAX_SPEED_MPS

#: The state row. Times, speeds, distances in SI units; flags 0/1; ``nan`` where the
#: reference holds None (the mass before any reading, the tracker's pending jump).
(S_ENERGY, S_HAS_LAST_TIME, S_LAST_TIME, S_LAST_POWER, S_SPEED, S_INDEX, S_DISTANCE, S_MASS,
 S_MASS_REG, S_SUF_MASS, S_SUF_FROM,
 T_INDEX, T_DISTANCE, T_OFFSET, T_OFF_ROUTE, T_JUMPED, T_PENDING, T_PENDING_COUNT,
 O_HAS, O_TIME, O_INDEX, O_DISTANCE, O_OFFSET, O_SPEED, O_MASS, O_ENERGY, O_REMAINING, O_TRIP,
 O_TIME_LEFT, O_FLAGS) = range(30)
N_STATE = 30
#: The tracker's part of the state row (:class:`ecp.matching.RouteTracker` reads it from here).
TRACKER_FIRST = T_INDEX

#: The constant row: route, vehicle, tracker options, loss-map grid and the GPS fit's cubic.
(C_HAS_TRACKER, C_HAS_GPS, C_FLAT, C_START_M, C_END_M, C_LAST_POINT, C_ACCEL2, C_MEFF_FACTOR,
 C_AERO, C_ROLLING, C_GRAVITY, C_AUX_W, C_GPS_NOISE_M, C_OFF_ROUTE_M, C_OFF_ROUTE2, C_LOOKAHEAD_M,
 C_WEIGHT, C_CONFIRM, C_V0, C_SV, C_SMAX, C_F0, C_SF, C_TMAX, C_NF1,
 C_LON0, C_LAT0, C_SLON, C_SLAT) = range(29)
C_CX = 29  #: ten cubic coefficients of x, then ten of y
C_CY = 39
N_CONST = 49

# ECPFlag's bits as plain ints (numba has no IntFlag)
_BAD_GPS, _OFF_ROUTE, _JUMPED, _BAD_SPEED, _BAD_POWER, _BAD_TIME, _MASS_UNREG, _BAD_MASS = (
    1, 2, 4, 8, 16, 32, 64, 128)
#: As :data:`ecp.online._ARRIVED_M` and ``_ARRIVED_STANDING_M`` (imported there from here).
ARRIVED_M = 1.0
ARRIVED_STANDING_M = 15.0
#: What :func:`step_one` returns when the reference raises: no usable mass yet.
ERR_NO_MASS = 1


@njit(cache=True, nogil=True, inline="always")
def _to_xy(c, lon, lat):
    """:meth:`ecp.geo.LocalFit.to_xy` with its coefficients from the constant row."""
    u = (lon - c[C_LON0]) * c[C_SLON]
    w = (lat - c[C_LAT0]) * c[C_SLAT]
    uu, ww, uw = u * u, w * w, u * w
    uuu, uuw, uww, www = uu * u, uu * w, u * ww, ww * w
    a, b = C_CX, C_CY
    x = (c[a] + c[a + 1] * u + c[a + 2] * w + c[a + 3] * uu + c[a + 4] * uw + c[a + 5] * ww
         + c[a + 6] * uuu + c[a + 7] * uuw + c[a + 8] * uww + c[a + 9] * www)
    y = (c[b] + c[b + 1] * u + c[b + 2] * w + c[b + 3] * uu + c[b + 4] * uw + c[b + 5] * ww
         + c[b + 6] * uuu + c[b + 7] * uuw + c[b + 8] * uww + c[b + 9] * www)
    return x, y


@njit(cache=True, nogil=True)
def nearest(seg, x, y):
    """:func:`ecp.matching.match_nearest` on the segment rows: (segment, foot distance [m],
    squared distance [m^2]) of the first segment nearest to the fix."""
    best_k = 0
    best_l2 = np.inf
    best_s = np.nan
    for k in range(seg.shape[1]):
        rx = x - seg[0, k]
        ry = y - seg[1, k]
        t = (rx * seg[2, k] + ry * seg[3, k]) * seg[5, k]
        t = min(max(t, 0.0), 1.0)
        ex = rx - t * seg[2, k]
        ey = ry - t * seg[3, k]
        l2 = ex * ex + ey * ey
        if l2 < best_l2:
            best_l2 = l2
            best_k = k
            best_s = seg[6, k] + t * seg[4, k]
    return best_k, best_s, best_l2


@njit(cache=True, nogil=True, inline="always")
def _track(st, c, seg, x, y, speed, dt):
    """:meth:`ecp.matching.RouteTracker.match` on the state row: the match's (segment,
    distance, offset), the tracker's state updated."""
    s_last = st[T_DISTANCE]
    s_pred = s_last + max(speed, 0.0) * max(dt, 0.0)
    s_min = s_last - c[C_GPS_NOISE_M]
    k, l2, s = track_rows(seg, s_min, 2.0 * s_pred - s_last + c[C_LOOKAHEAD_M], x, y, s_pred,
                          c[C_WEIGHT])
    st[T_JUMPED] = 0.0
    if k >= 0 and l2 <= c[C_OFF_ROUTE2]:
        st[T_OFF_ROUTE] = 0.0
        st[T_PENDING] = np.nan
        st[T_PENDING_COUNT] = 0.0
        st[T_INDEX] = k
        st[T_DISTANCE] = s
        st[T_OFFSET] = math.sqrt(l2)
        return k, s, st[T_OFFSET]
    bk, bs, bl2 = nearest(seg, x, y)
    b_off = math.sqrt(bl2)
    candidate = b_off <= c[C_OFF_ROUTE_M] and bs >= s_min
    pending = st[T_PENDING]
    if candidate and not math.isnan(pending) and \
            abs(bs - pending) <= c[C_LOOKAHEAD_M] + 2.0 * max(speed, 0.0) * dt:
        st[T_PENDING_COUNT] += 1.0
    elif candidate:
        st[T_PENDING_COUNT] = 1.0
    else:
        st[T_PENDING_COUNT] = 0.0
    st[T_PENDING] = bs if candidate else np.nan
    if st[T_PENDING_COUNT] >= c[C_CONFIRM]:
        st[T_OFF_ROUTE] = 0.0
        st[T_JUMPED] = 1.0
        st[T_INDEX] = bk
        st[T_DISTANCE] = bs
        st[T_OFFSET] = b_off
        st[T_PENDING] = np.nan
        st[T_PENDING_COUNT] = 0.0
        return bk, bs, b_off
    st[T_OFF_ROUTE] = 1.0
    return int(st[T_INDEX]), st[T_DISTANCE], b_off


@njit(cache=True, nogil=True, inline="always")
def _remaining(st, c, route, free, cells, suf, index, speed, mass):
    """:meth:`ecp.online.OnlineECP.remaining` for a valid speed and mass, the state-free
    suffix sums kept for the current mass in ``suf`` (filled from ``S_SUF_FROM`` on)."""
    if index >= c[C_LAST_POINT]:
        return 0.0, 0.0
    n = free.shape[1]
    lo = min(max(index, 0), n)
    if not st[S_SUF_MASS] == mass:  # a new mass (or none yet): the sums start again at the end
        suf[n] = 0.0
        st[S_SUF_FROM] = n
        st[S_SUF_MASS] = mass
    hi = int(st[S_SUF_FROM])
    flat = c[C_FLAT] != 0.0
    nf1 = int(c[C_NF1])
    if lo < hi:
        free_suffix_fill(suf, lo, hi, free, flat, mass, c[C_MEFF_FACTOR], c[C_ROLLING],
                         c[C_GRAVITY], c[C_AUX_W], cells, c[C_V0], c[C_SV], c[C_SMAX], c[C_F0],
                         c[C_SF], c[C_TMAX], nf1)
        st[S_SUF_FROM] = lo
    return remaining_energy_rows(route, free, suf, flat, mass, c[C_ACCEL2], index, speed,
                                 c[C_MEFF_FACTOR] * mass, c[C_AERO], c[C_ROLLING], c[C_GRAVITY],
                                 c[C_AUX_W], cells, c[C_V0], c[C_SV], c[C_SMAX], c[C_F0], c[C_SF],
                                 c[C_TMAX], nf1)


@njit(cache=True, nogil=True)
def step_one(st, c, route, free, seg, cells, suf, time_s, a, b, lonlat, speed, power, mass_ecas,
             standstill, kneeling, pedal):
    """One update of one bus (:meth:`ecp.online.OnlineECP._step_python`): the state row
    ``st`` and its outputs (``O_*``) written in place. ``a, b`` are lon/lat [deg] when
    ``lonlat``, else the route's x/y [m]; ``power`` is U I [W]. Returns 0, or
    :data:`ERR_NO_MASS` where the reference raises (the state then as far as it got)."""
    flags = 0
    if lonlat:
        if c[C_HAS_TRACKER] != 0.0 and math.isfinite(a) and math.isfinite(b):
            x, y = _to_xy(c, a, b)
        else:
            x = y = np.nan
    else:
        x, y = a, b
    # eq. (14): trapezoidal integral of U I
    if not math.isfinite(power):
        flags |= _BAD_POWER
        power = st[S_LAST_POWER]
    has_last = st[S_HAS_LAST_TIME] != 0.0
    dt = 0.0
    if has_last:
        dt = time_s - st[S_LAST_TIME]
        if not dt > 0.0:
            flags |= _BAD_TIME
            dt = 0.0
        else:
            st[S_ENERGY] += 0.5 * (power + st[S_LAST_POWER]) * dt
    if dt > 0.0 or not has_last:
        st[S_LAST_TIME] = time_s
        st[S_HAS_LAST_TIME] = 1.0
    st[S_LAST_POWER] = power
    # processed ECAS weight (section III-A)
    mass_ok = 0.0 < mass_ecas <= MAX_MASS_KG
    if not mass_ok:
        flags |= _BAD_MASS
    if standstill and not kneeling and not pedal and mass_ok:
        st[S_MASS] = mass_ecas
        st[S_MASS_REG] = 1.0
    elif st[S_MASS_REG] == 0.0:
        flags |= _MASS_UNREG
        if math.isnan(st[S_MASS]):
            if not mass_ok:
                return ERR_NO_MASS
            st[S_MASS] = mass_ecas
    if 0.0 <= speed <= MAX_SPEED_MPS:
        st[S_SPEED] = speed
    else:
        flags |= _BAD_SPEED
    offset = 0.0
    if c[C_HAS_TRACKER] == 0.0 or not (math.isfinite(x) and math.isfinite(y)):
        flags |= _BAD_GPS
    else:
        k, s, offset = _track(st, c, seg, x, y, st[S_SPEED], dt if dt > 0 else 1.0)
        if st[T_OFF_ROUTE] != 0.0:
            flags |= _OFF_ROUTE
        else:
            if st[T_JUMPED] != 0.0:
                flags |= _JUMPED
            st[S_INDEX] = k
            st[S_DISTANCE] = s
            to_go = c[C_END_M] - s
            if to_go <= ARRIVED_M or (standstill and to_go <= ARRIVED_STANDING_M):
                st[S_INDEX] = c[C_LAST_POINT]
    index = int(st[S_INDEX])
    remaining, time_left = _remaining(st, c, route, free, cells, suf, index, st[S_SPEED],
                                      st[S_MASS])
    st[O_HAS] = 1.0
    st[O_TIME] = time_s
    st[O_INDEX] = index
    st[O_DISTANCE] = st[S_DISTANCE] - c[C_START_M]
    st[O_OFFSET] = offset
    st[O_SPEED] = st[S_SPEED]
    st[O_MASS] = st[S_MASS]
    st[O_ENERGY] = st[S_ENERGY]
    st[O_REMAINING] = remaining
    st[O_TRIP] = st[S_ENERGY] + remaining
    st[O_TIME_LEFT] = time_left
    st[O_FLAGS] = flags
    return 0


@njit(cache=True, nogil=True)
def fleet_step(slots, time_s, lon, lat, speed, voltage, current, mass_ecas, standstill, kneeling,
               pedal, states, consts, routes, frees, segs, cells, sufs):
    """:func:`step_one` for the buses in ``slots`` (rows of ``states`` and ``consts``; the
    per-bus arrays in the typed lists), their signals as arrays in the order of ``slots``
    (lon/lat [deg], speed [m/s], U [V], I [A], ECAS weight [kg], the three flags). Returns
    -1, or the position in ``slots`` where :func:`step_one` failed (the buses after it not
    updated, as a loop over the reference stops at its exception)."""
    for p in range(slots.size):
        k = slots[p]
        err = step_one(states[k], consts[k], routes[k], frees[k], segs[k], cells[k], sufs[k],
                       time_s, lon[p], lat[p], True, speed[p], voltage[p] * current[p],
                       mass_ecas[p], standstill[p], kneeling[p], pedal[p])
        if err != 0:
            return p
    return -1
