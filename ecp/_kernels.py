"""Compiled per-step kernels of the on-line ECP (numba).

An update touches a handful of route points; at that size numpy's per-call overhead, not
arithmetic, is the cost (some 40 calls of about 0.5 us each). These kernels do the same work
in one compiled pass each. They compute exactly what :mod:`ecp.matching`,
:mod:`ecp.velocity` and :mod:`ecp.energy` define (tests hold them to the reference loop to
1e-9); the numpy functions remain the reference API and the path for loss models that are
not a :class:`ecp.loss.LossMap`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _bilinear_loss(cells, v, f, v0, sv, smax, f0, sf, tmax, nf1):
    """The loss map's bilinear value [W] at speed ``v`` [m/s] and force ``f`` [N]: the grid
    position clamped to the map, then the cell's four coefficients (one copy for both
    kernels, inlined by numba)."""
    s = (v - v0) * sv
    s = min(max(s, 0.0), smax)
    t = (f - f0) * sf
    t = min(max(t, 0.0), tmax)
    i = int(s)
    j = int(t)
    s -= i
    t -= j
    c = i * nf1 + j
    return ((cells[c, 3] * t + cells[c, 2]) * s + cells[c, 0]) + cells[c, 1] * t


@njit(cache=True, nogil=True)
def track(x0, y0, dx, dy, length, inv_len2, d0, s_min, s_max, x, y, s_pred, weight):
    """Best segment for a fix among those starting within [s_min, s_max] (plus the one that
    contains s_min): returns (segment, squared distance, foot distance).

    Cost: l^2 + ((s - s_pred) * weight)^2 over segments whose foot point s >= s_min; (-1, inf,
    nan) when none qualifies.
    """
    lo = max(np.searchsorted(d0, s_min, side="right") - 1, 0)
    hi = min(np.searchsorted(d0, s_max, side="right"), d0.size)
    best_k = -1
    best_cost = np.inf
    best_l2 = np.inf
    best_s = np.nan
    for k in range(lo, hi):
        rx = x - x0[k]
        ry = y - y0[k]
        t = (rx * dx[k] + ry * dy[k]) * inv_len2[k]
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
        ex = rx - t * dx[k]
        ey = ry - t * dy[k]
        l2 = ex * ex + ey * ey
        s = d0[k] + t * length[k]
        if s < s_min:
            continue
        w = (s - s_pred) * weight
        cost = l2 + w * w
        if cost < best_cost:
            best_cost = cost
            best_k = k
            best_l2 = l2
            best_s = s
    return best_k, best_l2, best_s


@njit(cache=True, nogil=True)
def loss_map(cells, v0, sv, smax, f0, sf, tmax, nf1, speed, force):
    """Bilinear loss-map lookup, identical to :meth:`ecp.loss.LossMap.scalar`."""
    s = (speed - v0) * sv
    t = (force - f0) * sf
    s = min(max(s, 0.0), smax)
    t = min(max(t, 0.0), tmax)
    i = int(s)
    j = int(t)
    s -= i
    t -= j
    c = i * nf1 + j
    return cells[c, 0] + t * cells[c, 1] + s * (cells[c, 2] + t * cells[c, 3])


@njit(cache=True, nogil=True)
def remaining_energy(d, seg_len, q, backward, forward, triangle, roll, suffix, suffix_time,
                     a2, index, speed, meff, aero, aux, cells, v0, sv, smax, f0, sf, tmax, nf1):
    """(E_remaining [J], remaining time [s]) from point ``index`` at ``speed``: the
    state-dependent head of the profile, point by point until it merges with the state-free
    profile, plus the precomputed suffix sums of the state-free profile's segment energies and
    times (see :meth:`ecp.online.OnlineECP.remaining_energy_j`)."""
    n = d.size
    if index >= n - 1:
        return 0.0, 0.0
    v2 = speed * speed
    d_i = d[index]
    low_cone = min(v2, forward[index])
    run_min = np.inf
    v_prev = speed
    energy = 0.0
    time = 0.0
    for j in range(index + 1, n):
        if q[j] < run_min:
            run_min = q[j]
        base = a2 * (d[j] - d_i)
        env = min(a2 * d[j] + run_min, backward[j])
        u = min(v2 + base, env)
        if u < 0.0:
            u = 0.0
        v = math.sqrt(u)
        k = j - 1
        dd = seg_len[k]
        vsum = v_prev + v
        dt = 2.0 * dd / vsum if vsum > 1e-12 else 2.0 * dd / 1e-12
        if triangle[k] < dt:
            dt = triangle[k]
        vs = dd / dt
        force = meff * ((v - v_prev) / dt) + aero * vs * vs + roll[k]
        loss = loss_map(cells, v0, sv, smax, f0, sf, tmax, nf1, vs, force)
        energy += force * dd + (loss + aux) * dt
        time += dt
        if low_cone + base >= env:
            return energy + suffix[j], time + suffix_time[j]
        v_prev = v
    return energy, time


@njit(cache=True, nogil=True)
def free_suffix(v_seg, accel, dt, dd, grade, mass, meff, aero, cr, g_acc, aux,
                cells, v0, sv, smax, f0, sf, tmax, nf1):
    """Suffix sums of the state-free profile's segment energies [J] (n,) and the per-segment
    rolling (plus grade) force [N] (n-1,) for one mass: the work of
    :meth:`ecp.online.OnlineECP._mass_terms`, in the operation order of
    :func:`ecp.energy.segment_energy_j` and :meth:`ecp.loss.LossMap.__call__` so that the
    numbers are the numpy path's. ``grade`` of size 0 means a flat route."""
    m = v_seg.size
    suffix = np.empty(m + 1)
    roll = np.empty(m)
    flat = grade.size == 0
    acc = 0.0
    suffix[m] = 0.0
    mg = mass * g_acc
    roll_flat = cr * mass * g_acc
    for k in range(m - 1, -1, -1):
        v = v_seg[k]
        f = meff * mass * accel[k] + aero * v * v
        if flat:
            f = f + roll_flat
            roll[k] = roll_flat
        else:
            g = grade[k]
            f = f + mg * (cr + g) * (1.0 / math.sqrt(1.0 + g * g))
            roll[k] = mg * (cr + g) / math.sqrt(1.0 + g * g)
        loss = _bilinear_loss(cells, v, f, v0, sv, smax, f0, sf, tmax, nf1)
        acc += (f * v + loss + aux) * dt[k]
        suffix[k] = acc
    return suffix, roll



@njit(cache=True, nogil=True)
def profile(distance, d, q, backward, a2, index, speed, accel_limit, decel_limit):
    """Speeds [m/s] and arrival times [s] at points ``index..N-1``: eqs. (5)-(8) in one pass.

    The same operations, in the same order, as :func:`ecp.velocity.predicted_speed_sq` and
    :func:`ecp.energy.segment_kinematics` (``distance`` the route's own distances for the
    segment lengths, ``d`` the tables' shifted ones for the cones)."""
    n = d.size
    m = n - index
    v = np.empty(m)
    t = np.empty(m)
    v[0] = speed
    t[0] = 0.0
    v2 = speed * speed
    d_i = d[index]
    tri_coef = 1.0 / accel_limit - 1.0 / decel_limit
    run_min = np.inf
    time = 0.0
    for j in range(index + 1, n):
        if q[j] < run_min:
            run_min = q[j]
        env = min(a2 * d[j] + run_min, backward[j])
        u = min(v2 + a2 * (d[j] - d_i), env)
        if u < 0.0:
            u = 0.0
        vj = math.sqrt(u)
        k = j - index
        dd = distance[j] - distance[j - 1]
        vsum = v[k - 1] + vj
        dt = 2.0 * dd / (vsum if vsum > 1e-12 else 1e-12)
        tri = math.sqrt(2.0 * dd * tri_coef)
        if tri < dt:
            dt = tri
        time += dt
        v[k] = vj
        t[k] = time
    return v, t


@njit(cache=True, nogil=True)
def segment_energies(distance, speed, grade, mass, meff, aero, cr, g_acc, aux, accel_limit,
                     decel_limit, cells, v0, sv, smax, f0, sf, tmax, nf1):
    """Energy of each segment of a profile [J] (n-1,): :func:`ecp.energy.segment_energy_j`
    for a :class:`ecp.loss.LossMap`, in its operation order. ``grade`` of size 0: flat."""
    m = distance.size - 1
    out = np.empty(m)
    flat = grade.size == 0
    tri_coef = 1.0 / accel_limit - 1.0 / decel_limit
    m_eff = meff * mass
    roll_flat = cr * mass * g_acc
    mg = mass * g_acc
    for k in range(m):
        dd = distance[k + 1] - distance[k]
        vsum = speed[k] + speed[k + 1]
        dt = 2.0 * dd / (vsum if vsum > 1e-12 else 1e-12)
        tri = math.sqrt(2.0 * dd * tri_coef)
        if tri < dt:
            dt = tri
        v = dd / dt
        a = (speed[k + 1] - speed[k]) / dt
        f = m_eff * a + aero * v * v
        if flat:
            f = f + roll_flat
        else:
            g = grade[k]
            f = f + mg * (cr + g) * (1.0 / math.sqrt(1.0 + g * g))
        loss = _bilinear_loss(cells, v, f, v0, sv, smax, f0, sf, tmax, nf1)
        out[k] = (f * v + loss + aux) * dt
    return out


@njit(cache=True, nogil=True)
def first_outside(values, lo, hi):
    """Index of the first value not in [lo, hi] (NaN included), or -1 when all are."""
    for k in range(values.size):
        x = values[k]
        if not (x >= lo and x <= hi):
            return k
    return -1


@njit(cache=True, nogil=True)
def remaining_energy_states(d, seg_len, q, backward, forward, triangle, roll, suffix,
                            suffix_time, a2, indices, speeds, meff, aero, aux, cells, v0, sv,
                            smax, f0, sf, tmax, nf1):
    """E_remaining [J] of many (index, speed) states of one mass: :func:`remaining_energy`
    for each, in one compiled call."""
    out = np.empty(indices.size)
    for s in range(indices.size):
        out[s] = remaining_energy(d, seg_len, q, backward, forward, triangle, roll, suffix,
                                  suffix_time, a2, indices[s], speeds[s], meff, aero, aux,
                                  cells, v0, sv, smax, f0, sf, tmax, nf1)[0]
    return out


# ------------------------------------------------------------ the per-update entry points
# What :class:`ecp.online.OnlineECP` calls each update. numba unboxes every array argument on
# each call (about 0.7 us each on the 2-core test machine, more than an update's arithmetic),
# so a route's tables come as the rows of one 2-D array. The per-segment terms that do not
# depend on the mass (aero * v^2, c_r + grade, sqrt(1 + grade^2) and its inverse) are
# computed once per route, and the rolling force where it is used, not for every segment of
# every new mass; each is the same expression as in :func:`free_suffix` and
# :func:`remaining_energy`, evaluated in the same order, so the numbers are the same bits
# (tests/ecp/test_online.py holds them to those two kernels).

#: Rows of the route table of :func:`remaining_energy_rows` (n = route points; per-segment
#: rows padded with one trailing 0).
(ROUTE_D, ROUTE_SEG_LEN, ROUTE_Q, ROUTE_BACKWARD, ROUTE_FORWARD, ROUTE_TRIANGLE,
 ROUTE_SUFFIX_TIME) = range(7)
#: Rows of the free-profile table of :func:`free_suffix_fill` (n - 1 = segments): speed,
#: acceleration and time of the state-free profile, aero_coef * v^2, c_r + grade,
#: 1 / sqrt(1 + grade^2) and sqrt(1 + grade^2) (the last three unused on a flat route).
FREE_V, FREE_ACCEL, FREE_DT, FREE_AERO_V2, FREE_CR_GRADE, FREE_INV_SEC, FREE_SEC = range(7)


@njit(cache=True, nogil=True, inline="always")
def _rolling_force(free, k, flat, mg, roll_flat):
    """The rolling (plus grade) force of segment ``k`` [N], as :func:`free_suffix`'s ``roll``."""
    if flat:
        return roll_flat
    return mg * free[FREE_CR_GRADE, k] / free[FREE_SEC, k]


@njit(cache=True, nogil=True)
def free_suffix_fill(suffix, lo, hi, free, flat, mass, meff, cr, g_acc, aux,
                     cells, v0, sv, smax, f0, sf, tmax, nf1):
    """Fill ``suffix[lo:hi]`` of :func:`free_suffix`'s suffix sums [J] in place, continuing
    the sum from ``suffix[hi]`` (already filled; 0 at the route's end).

    The sum runs from the end backwards, so a suffix filled from ``hi`` down and extended
    below ``hi`` later holds the bits of one filled in one pass: an update reads it only from
    its matched point on, and a stopped bus registers a new mass every step."""
    acc = suffix[hi]
    mg = mass * g_acc
    roll_flat = cr * mass * g_acc
    meff_mass = meff * mass
    for k in range(hi - 1, lo - 1, -1):
        v = free[FREE_V, k]
        f = meff_mass * free[FREE_ACCEL, k] + free[FREE_AERO_V2, k]
        if flat:
            f = f + roll_flat
        else:
            f = f + mg * free[FREE_CR_GRADE, k] * free[FREE_INV_SEC, k]
        loss = _bilinear_loss(cells, v, f, v0, sv, smax, f0, sf, tmax, nf1)
        acc += (f * v + loss + aux) * free[FREE_DT, k]
        suffix[k] = acc


@njit(cache=True, nogil=True)
def remaining_energy_rows(route, free, suffix, flat, mass, a2, index, speed, meff, aero, cr,
                          g_acc, aux, cells, v0, sv, smax, f0, sf, tmax, nf1):
    """:func:`remaining_energy` on the rows of ``route`` (7, n) and ``free`` (7, n - 1), with
    the mass's suffix sums (filled from ``index`` on) and ``mass`` [kg] for the rolling force;
    ``meff`` is the effective mass factor times the mass [kg]."""
    d = route[ROUTE_D]
    n = d.size
    if index >= n - 1:
        return 0.0, 0.0
    q = route[ROUTE_Q]
    backward = route[ROUTE_BACKWARD]
    mg = mass * g_acc
    roll_flat = cr * mass * g_acc
    v2 = speed * speed
    d_i = d[index]
    low_cone = min(v2, route[ROUTE_FORWARD, index])
    run_min = np.inf
    v_prev = speed
    energy = 0.0
    time = 0.0
    for j in range(index + 1, n):
        if q[j] < run_min:
            run_min = q[j]
        base = a2 * (d[j] - d_i)
        env = min(a2 * d[j] + run_min, backward[j])
        u = min(v2 + base, env)
        if u < 0.0:
            u = 0.0
        v = math.sqrt(u)
        k = j - 1
        dd = route[ROUTE_SEG_LEN, k]
        vsum = v_prev + v
        dt = 2.0 * dd / vsum if vsum > 1e-12 else 2.0 * dd / 1e-12
        if route[ROUTE_TRIANGLE, k] < dt:
            dt = route[ROUTE_TRIANGLE, k]
        vs = dd / dt
        force = meff * ((v - v_prev) / dt) + aero * vs * vs + _rolling_force(free, k, flat, mg,
                                                                             roll_flat)
        loss = loss_map(cells, v0, sv, smax, f0, sf, tmax, nf1, vs, force)
        energy += force * dd + (loss + aux) * dt
        time += dt
        if low_cone + base >= env:
            return energy + suffix[j], time + route[ROUTE_SUFFIX_TIME, j]
        v_prev = v
    return energy, time


@njit(cache=True, nogil=True)
def track_rows(seg, s_min, s_max, x, y, s_pred, weight):
    """:func:`track` with the segment table as the rows of ``seg`` (7, segments): x0, y0,
    dx, dy, length, 1/length^2, start distance."""
    return track(seg[0], seg[1], seg[2], seg[3], seg[4], seg[5], seg[6], s_min, s_max, x, y,
                 s_pred, weight)
