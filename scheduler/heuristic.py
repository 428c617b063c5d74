"""Static plan for large instances: best-fit by departure with opportunity-charging insertion.

Trips are taken in departure order. For trip j every open block whose last trip i connects to j in
time is a candidate; its energy at the start of j is computed with the linear (CC) planning model,
charging on the connection (to the CC cap, at the charger of ``scheduler.connections``) whenever that
raises the energy and a plug is free for the needed time. Among candidates that reach j with at least
``max(reserve, E_j + soc_min)`` the one with the shortest idle gap wins (ties: more energy); if none
qualifies a new block pulls out of the depot. O(n_trips * n_blocks) with numpy over blocks.
"""

from __future__ import annotations

import time

import numpy as np

from ecp.errors import InputError
from scheduler.bounds import fleet_lower_bound
from scheduler.connections import TripArrays, connect, start_energy_lower_bound
from scheduler.model import Instance
from scheduler.plan import Block, ChargingSlot, Plan, StaticPlanConfig, planning_energy


def _max_overlap(starts: list[float], ends: list[float], s: float, e: float) -> int:
    """Most existing intervals active at once inside [s, e)."""
    if not starts:
        return 0
    st, en = np.asarray(starts), np.asarray(ends)
    hit = (st < e) & (en > s)
    if not hit.any():
        return 0
    ev = np.concatenate([np.maximum(st[hit], s), en[hit]])
    d = np.concatenate([np.ones(hit.sum()), -np.ones(hit.sum())])
    order = np.lexsort((d, ev))
    return int(np.max(np.cumsum(d[order])))


def solve_heuristic(instance: Instance, config: StaticPlanConfig = StaticPlanConfig()) -> Plan:
    t0 = time.perf_counter()
    b = instance.fleet.battery
    C = b.capacity_j
    energy = planning_energy(instance, config.safety_margin)
    ta = TripArrays.build(instance, energy, config.arrival_buffer_soc, config.parked_power_w,
                          config.parked_rule, config.parked_rewarm_j)
    lb = start_energy_lower_bound(instance, ta)
    trips = instance.timetable.trips
    last: list[int] = []
    e_end: list[float] = []
    seqs: list[list[int]] = []
    starts: list[list[float]] = []
    slots: list[ChargingSlot] = []
    occ = {c.charger_id: ([], []) for c in instance.chargers}
    pull = b.initial_soc * C - ta.pullout_energy_j
    for j in range(len(trips)):
        chosen = None
        if last:
            li = np.asarray(last)
            c = connect(instance, ta, li, np.full(len(li), j), config.min_charge_s)
            ee = np.asarray(e_end)
            e_plain = ee - c["dh_energy_j"]
            mid = ee - c["pre_charge_energy_j"]
            win = c["charge_end_s"] - c["charge_start_s"]
            added = np.minimum(c["charge_rate_w"] * win, np.maximum(c["charge_cap_j"] - mid, 0.0))
            can_charge = (c["charger"] >= 0) & (mid >= b.soc_min * C)
            e_charge = np.where(can_charge, ee - c["via_energy_j"] + added, -np.inf)
            best = np.maximum(e_plain, e_charge)
            cand = np.nonzero(c["feasible"] & (best >= lb[j]))[0]
            gap = ta.departure_s[j] - ta.arrival_s[li]
            for k in cand[np.lexsort((-best[cand], gap[cand]))]:
                if e_charge[k] > e_plain[k]:
                    ch = instance.chargers[c["charger"][k]]
                    s = float(c["charge_start_s"][k])
                    e = s + float(added[k]) / float(c["charge_rate_w"][k])
                    if _max_overlap(*occ[ch.charger_id], s, e) < ch.points:
                        occ[ch.charger_id][0].append(s)
                        occ[ch.charger_id][1].append(e)
                        chosen = (int(k), float(e_charge[k]), ChargingSlot(int(k), ch.charger_id, trips[j].trip_id,
                                                                            s, e, float(added[k])))
                        break
                if e_plain[k] >= lb[j]:
                    chosen = (int(k), float(e_plain[k]), None)
                    break
        if chosen is None:
            if pull[j] < lb[j]:
                raise InputError(f"trip {trips[j].trip_id}: cannot be served even by a fresh bus from the depot")
            last.append(j)
            e_end.append(pull[j] - energy[j])
            seqs.append([j])
            starts.append([float(pull[j])])
            continue
        k, e_start, slot = chosen
        if slot is not None:
            slots.append(slot)
        last[k] = j
        e_end[k] = e_start - energy[j]
        seqs[k].append(j)
        starts[k].append(e_start)
    blocks = tuple(Block(k, tuple(trips[i].trip_id for i in s), tuple(st)) for k, (s, st) in enumerate(zip(seqs, starts)))
    fleet = len(blocks)
    return Plan(blocks, tuple(slots), "heuristic", "feasible", time.perf_counter() - t0,
                fleet_lower_bound(instance, energy), config.safety_margin, float(fleet * config.fleet_weight_eur), config.arrival_buffer_soc,
                config.parked_power_w, config.parked_rule, config.parked_rewarm_j)
