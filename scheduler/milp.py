r"""Exact static plan: vehicle scheduling with energy and charging as a MILP (scipy/HiGHS).

Sets: trips i in I; time-feasible connections a = (i -> j) in A (see ``scheduler.connections``);
A_c the connections with a charging opportunity (charger c(a), window W_a = [ws_a, we_a]).
Data: E_i planned trip energy (ECP empty road x safety margin), D0_a direct deadhead energy,
Dc_a deadhead energy when charging (via the depot for option B), D1_a deadhead energy before the
charger, r_a = P*eta charge rate, cap_a = min(soc_max, s_th)*C, L_i = max(reserve*C, E_i + (soc_min + buffer)*C),
P_i = initial_soc*C - dh_energy(depot, orig_i), M = 2C.

Variables: x_a in {0,1} (connection used), s_i in {0,1} (block starts with i, i.e. a bus pulls out),
y_a in {0,1} (charge on a), q_a >= 0 (energy charged on a), e_i in [L_i, soc_max*C] (energy at the
start of trip i).

    min   w_F sum_i s_i + sum_{a in A_c} (p_a / eta - v) q_a + p_dh (sum_a D0_a x_a + sum_{A_c} (Dc_a - D0_a) y_a)
    s.t.  sum_{a=(.,j)} x_a + s_j = 1                                   (every trip has one predecessor)
          sum_{a=(i,.)} x_a <= 1                                        (at most one successor)
          e_j = e_i - E_i - D0_a x_a - (Dc_a - D0_a) y_a + q_a   if x_a = 1  (two big-M rows)
          e_i = P_i                                            if s_i = 1  (two big-M rows)
          e_i - E_i - D1_a + q_a <= cap_a                      if y_a = 1  (CC region only)
          e_i - E_i - D1_a y_a >= soc_min*C                              (reach the depot charger)
          q_a <= r_a (we_a - ws_a) y_a,   y_a <= x_a
          sum_{b at charger c: ws_b <= ws_a < we_b} y_b <= points_c      (plugs; interval cliques)

p_a is the mean tariff over W_a, p_dh the mean tariff of the day, w_F the weight of one bus, so the
fleet size is minimised first; v the credit of a kWh charged (``charge_credit_eur_per_kwh``): with
v >= p_a / eta the plan charges as much as the window and the CC cap allow (slack for the day)
instead of to the minimum. D0, Dc include the parked bus's draw over the idle gap
(``parked_power_w``, see :mod:`scheduler.connections`). A bus that charges on a blocks a plug for the whole window (conservative);
the extracted slot is the first q_a / r_a seconds of the window.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix

from ecp.errors import InputError
from scheduler.connections import TripArrays, all_arcs, start_energy_lower_bound
from scheduler.model import J_PER_KWH, Instance
from scheduler.plan import Block, ChargingSlot, Plan, StaticPlanConfig, planning_energy
from scheduler.bounds import fleet_lower_bound


class _Rows:
    def __init__(self) -> None:
        self.r, self.c, self.v, self.lo, self.hi = [], [], [], [], []
        self.n = 0

    def add(self, cols, vals, lo, hi) -> None:
        self.r += [self.n] * len(cols)
        self.c += list(cols)
        self.v += list(vals)
        self.lo.append(lo)
        self.hi.append(hi)
        self.n += 1


def charge_credit(instance: Instance, config: StaticPlanConfig) -> float:
    """The credit of a planned kWh charged [EUR/kWh] (see ``StaticPlanConfig``)."""
    if config.charge_credit_eur_per_kwh is not None:
        return float(config.charge_credit_eur_per_kwh)
    if not instance.chargers:
        return 0.0
    top = max(p for _, p in instance.tariff.bands)
    return top / min(c.efficiency for c in instance.chargers)


def solve_milp(instance: Instance, config: StaticPlanConfig = StaticPlanConfig()) -> Plan | None:
    """Solve the MILP of the module docstring; None when HiGHS finds no solution within the limit."""
    t0 = time.perf_counter()
    b = instance.fleet.battery
    # HiGHS is numerically fragile with joule-sized big-M rows, so the model is built in kWh.
    u = J_PER_KWH
    C = b.capacity_j / u
    M = 2.0 * C
    energy_j = planning_energy(instance, config.safety_margin)
    ta = TripArrays.build(instance, energy_j, config.arrival_buffer_soc, config.parked_power_w,
                          config.parked_rule, config.parked_rewarm_j)
    energy = energy_j / u
    n = len(energy)
    lb = start_energy_lower_bound(instance, ta) / u
    bad = np.nonzero(lb > b.soc_max * C + 1e-6)[0]
    if len(bad):
        tid = instance.timetable.trips[bad[0]].trip_id
        raise InputError(f"trip {tid}: planned energy with margin exceeds the usable battery window")
    arcs = all_arcs(instance, ta, config.min_charge_s, config.max_gap_s)
    A = len(arcs["src"])
    ch_idx = np.nonzero(arcs["charger"] >= 0)[0]
    Ac = len(ch_idx)
    ox, oy, oq, os_, oe = 0, A, A + Ac, A + 2 * Ac, A + 2 * Ac + n
    nv = oe + n
    src, dst = arcs["src"], arcs["dst"]
    d0, dc, d1 = arcs["dh_energy_j"] / u, arcs["via_energy_j"] / u, arcs["pre_charge_energy_j"] / u
    rate = arcs["charge_rate_w"] / u  # kWh per s
    cap_e = arcs["charge_cap_j"] / u
    window = arcs["charge_end_s"] - arcs["charge_start_s"]
    rows = _Rows()
    for j in range(n):
        a_in = np.nonzero(dst == j)[0]
        rows.add([ox + a for a in a_in] + [os_ + j], [1.0] * (len(a_in) + 1), 1.0, 1.0)
        a_out = np.nonzero(src == j)[0]
        if len(a_out):
            rows.add([ox + a for a in a_out], [1.0] * len(a_out), -np.inf, 1.0)
    pos_c = {int(a): k for k, a in enumerate(ch_idx)}
    for a in range(A):
        i, j = int(src[a]), int(dst[a])
        cols = [oe + j, oe + i, ox + a]
        if a in pos_c:
            k = pos_c[a]
            extra_c, extra_v = [oy + k, oq + k], [dc[a] - d0[a], -1.0]
        else:
            extra_c, extra_v = [], []
        rows.add(cols + extra_c, [1.0, -1.0, d0[a] + M] + extra_v, -np.inf, M - energy[i])
        rows.add(cols + extra_c, [-1.0, 1.0, M - d0[a]] + [-v for v in extra_v], -np.inf, M + energy[i])
    pull = b.initial_soc * C - ta.pullout_energy_j / u
    for i in range(n):
        rows.add([oe + i, os_ + i], [1.0, M], -np.inf, M + pull[i])
        rows.add([oe + i, os_ + i], [-1.0, M], -np.inf, M - pull[i])
    for k, a in enumerate(ch_idx):
        i = int(src[a])
        rows.add([oe + i, oy + k, oq + k], [1.0, M - d1[a], 1.0], -np.inf, cap_e[a] + M + energy[i])
        if d1[a] > 0:
            rows.add([oe + i, oy + k], [-1.0, d1[a]], -np.inf, -energy[i] - b.soc_min * C)
        rows.add([oq + k, oy + k], [1.0, -rate[a] * window[a]], -np.inf, 0.0)
        rows.add([oy + k, ox + a], [1.0, -1.0], -np.inf, 0.0)
    for c_k, charger in enumerate(instance.chargers):
        mine = np.nonzero(arcs["charger"][ch_idx] == c_k)[0]
        ws, we = arcs["charge_start_s"][ch_idx][mine], arcs["charge_end_s"][ch_idx][mine]
        for tau in np.unique(ws):
            cover = mine[(ws <= tau) & (we > tau)]
            if len(cover) > charger.points:
                rows.add([oy + k for k in cover], [1.0] * len(cover), -np.inf, float(charger.points))
    cost = np.zeros(nv)
    credit = charge_credit(instance, config)
    dep = ta.departure_s
    p_day = instance.tariff.mean_price_eur_per_kwh(float(dep.min()), float(ta.arrival_s.max()))
    cost[ox:ox + A] = p_day * d0
    for k, a in enumerate(ch_idx):
        eta = instance.chargers[arcs["charger"][a]].efficiency
        p = instance.tariff.mean_price_eur_per_kwh(arcs["charge_start_s"][a], arcs["charge_end_s"][a])
        cost[oq + k] = p / eta - credit
        cost[oy + k] = p_day * (dc[a] - d0[a])
    cost[os_:os_ + n] = config.fleet_weight_eur + p_day * ta.pullout_energy_j / u
    lo = np.zeros(nv)
    hi = np.ones(nv)
    hi[oq:oq + Ac] = rate[ch_idx] * window[ch_idx]
    lo[oe:oe + n] = lb
    hi[oe:oe + n] = b.soc_max * C
    integrality = np.zeros(nv)
    integrality[ox:ox + A] = 1
    integrality[oy:oy + Ac] = 1
    integrality[os_:os_ + n] = 1
    mat = coo_matrix((rows.v, (rows.r, rows.c)), shape=(rows.n, nv)).tocsr()
    res = milp(cost, constraints=LinearConstraint(mat, rows.lo, rows.hi), integrality=integrality,
               bounds=Bounds(lo, hi), options={"time_limit": config.milp_time_limit_s,
                                                     "node_limit": config.milp_node_limit, "disp": False})
    if res.x is None:
        return None
    x = res.x
    succ = {int(src[a]): int(dst[a]) for a in range(A) if x[ox + a] > 0.5}
    used = {(int(src[a]), int(dst[a])): a for a in range(A) if x[ox + a] > 0.5}
    trips = instance.timetable.trips
    blocks, slots = [], []
    for i in [i for i in range(n) if x[os_ + i] > 0.5]:
        seq = [i]
        while seq[-1] in succ:
            seq.append(succ[seq[-1]])
        bid = len(blocks)
        blocks.append(Block(bid, tuple(trips[k].trip_id for k in seq), tuple(float(x[oe + k]) * u for k in seq)))
        for i_prev, v in zip(seq, seq[1:]):
            a = used[(i_prev, v)]
            if a in pos_c and x[oy + pos_c[a]] > 0.5 and x[oq + pos_c[a]] > 1e-6:
                q = float(x[oq + pos_c[a]]) * u
                start = float(arcs["charge_start_s"][a])
                slots.append(ChargingSlot(bid, instance.chargers[arcs["charger"][a]].charger_id, trips[v].trip_id,
                                          start, start + q / float(arcs["charge_rate_w"][a]), q))
    status = "optimal" if res.status == 0 else "limit"  # node or time limit: best found
    return Plan(tuple(blocks), tuple(slots), "milp", status, time.perf_counter() - t0,
                fleet_lower_bound(instance, energy_j, ta, config.min_charge_s), config.safety_margin, float(res.fun), config.arrival_buffer_soc,
                config.parked_power_w, config.parked_rule, config.parked_rewarm_j)
