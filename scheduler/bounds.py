"""Lower bounds on the fleet size of a static plan.

* overlap: every bus holds a trip i during ``[dep_i, arr_i + min_turnaround)``, so the fleet is at
  least the largest number of such intervals covering one instant.
* energy: with k buses, total trip energy E <= k*U + Q where U = (initial_soc - soc_min)*C is the
  usable energy a bus starts with and Q the energy all chargers can add. Q is bounded both by the
  charger plugs, Q <= sum_c points_c*P_c*eta_c*T, and by buses not charging while driving,
  Q <= P_max*eta*(k*T - D) with D the total driving time and T the service span. Hence
  k >= (E - Q_plugs)/U and k >= (E + P*D)/(U + P*T).
"""

from __future__ import annotations

import math

import numpy as np

from scheduler.model import Instance
from scheduler.plan import FleetLowerBound


def overlap_bound(departure_s: np.ndarray, arrival_s: np.ndarray, turnaround_s: float) -> int:
    ends = np.asarray(arrival_s, dtype=float) + turnaround_s
    ev = np.concatenate([np.asarray(departure_s, dtype=float), ends])
    d = np.concatenate([np.ones(len(ends)), -np.ones(len(ends))])
    order = np.lexsort((d, ev))  # ends (-1) before starts at the same instant
    return int(np.max(np.cumsum(d[order])))


def energy_bound(instance: Instance, energy_j: np.ndarray) -> int:
    b = instance.fleet.battery
    tt = instance.timetable
    dep, arr = tt.column("departure_s"), tt.column("arrival_s")
    span = float(arr.max() - dep.min())
    total = float(np.sum(energy_j))
    usable = (b.initial_soc - b.soc_min) * b.capacity_j
    if not instance.chargers:
        return max(1, math.ceil(total / usable - 1e-9))
    q_plugs = sum(c.points * c.power_w * c.efficiency for c in instance.chargers) * span
    p_max = max(c.power_w * c.efficiency for c in instance.chargers)
    driving = float(np.sum(arr - dep))
    k1 = (total - q_plugs) / usable
    k2 = (total + p_max * driving) / (usable + p_max * span)
    return max(1, math.ceil(max(k1, k2) - 1e-9))


def fleet_lower_bound(instance: Instance, energy_j: np.ndarray) -> FleetLowerBound:
    tt = instance.timetable
    return FleetLowerBound(
        overlap=overlap_bound(tt.column("departure_s"), tt.column("arrival_s"), instance.min_turnaround_s),
        energy=energy_bound(instance, energy_j),
    )
