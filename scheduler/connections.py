"""Trip-to-trip connections with their charging opportunity, and block energy simulation.

A connection i -> j is time-feasible when ``dep_j >= arr_i + min_turnaround + dh_time(dest_i, orig_j)``.
Its charging opportunity is (A) the charger at ``dest_i`` during ``[arr_i, dep_j - dh(dest_i, orig_j)]``,
else (B) the depot charger via the depot during
``[arr_i + dh(dest_i, depot), dep_j - dh(depot, orig_j)]``; only windows of at least ``min_charge_s``
count. A parked bus draws ``parked_power_w`` (its auxiliaries) over the whole idle gap
``dep_j - dh(dest_i, orig_j) - arr_i``, or under a parked-bus rule ``parked_rule``
(:meth:`scheduler.parked.ParkedAuxRule.planned_energy_j`: warm for the layover, then standby, plus
the cabin's rewarm ``parked_rewarm_j``, the rule the co-simulation applies); it is added to the connection's deadhead energies (also
while charging, which is conservative: a plugged-in bus's auxiliaries run on the charger).
Planning uses the linear (CC) part of the charger only: energy added is
``min(P*eta*duration, cap - e)`` with ``cap = min(soc_max, cv_threshold) * C``, which the CC-CV physics
always delivers, so plans are conservative.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scheduler.model import Instance
from scheduler.parked import ParkedAuxRule

#: :func:`simulate_block`'s tolerance on energies, as a fraction of the pack's capacity (the
#: chain bound of :mod:`scheduler.bounds` takes it in the lenient direction, so keep them one)
ENERGY_TOL_FRACTION = 1e-6
#: seconds a charging slot may exceed its window in :func:`simulate_block`
WINDOW_TOL_S = 1e-6


@dataclass(frozen=True, eq=False)
class TripArrays:
    """Column arrays of the timetable plus the planning energy of every trip [J]."""

    departure_s: np.ndarray
    arrival_s: np.ndarray
    origin: np.ndarray
    destination: np.ndarray
    energy_j: np.ndarray
    pullout_time_s: np.ndarray
    pullout_energy_j: np.ndarray
    arrival_buffer_j: float = 0.0
    parked_power_w: float = 0.0
    parked_rule: ParkedAuxRule | None = None
    parked_rewarm_j: float = 0.0

    @classmethod
    def build(cls, instance: Instance, energy_j: np.ndarray, arrival_buffer_soc: float = 0.0,
              parked_power_w: float = 0.0, parked_rule: ParkedAuxRule | None = None,
              parked_rewarm_j: float = 0.0) -> "TripArrays":
        tt, dh = instance.timetable, instance.deadheads
        orig = np.array([dh.idx(t.origin) for t in tt.trips])
        dest = np.array([dh.idx(t.destination) for t in tt.trips])
        depot = dh.idx(instance.fleet.depot)
        return cls(tt.column("departure_s").astype(float), tt.column("arrival_s").astype(float), orig, dest,
                   np.asarray(energy_j, dtype=float), dh.time_s[depot, orig], dh.energy_j[depot, orig],
                   arrival_buffer_soc * instance.fleet.battery.capacity_j, float(parked_power_w),
                   parked_rule, float(parked_rewarm_j))

    def parked_energy_j(self, gap_s: np.ndarray) -> np.ndarray:
        """Pack energy of a bus parked for ``gap_s`` [s] (module docstring)."""
        if self.parked_rule is None:
            return self.parked_power_w * np.maximum(gap_s, 0.0)
        return self.parked_rule.planned_energy_j(gap_s, self.parked_power_w, self.parked_rewarm_j)


def charger_by_location(instance: Instance) -> np.ndarray:
    """Index into ``instance.chargers`` for every deadhead location, -1 where there is none."""
    out = np.full(len(instance.deadheads.locations), -1)
    for k, c in enumerate(instance.chargers):
        out[instance.deadheads.idx(c.location)] = k
    return out


def connect(instance: Instance, ta: TripArrays, i: np.ndarray, j: np.ndarray, min_charge_s: float) -> dict:
    """Vectorised connection data for trip-index pairs (i, j); see module docstring."""
    dh = instance.deadheads
    b = instance.fleet.battery
    depot = dh.idx(instance.fleet.depot)
    loc_ch = charger_by_location(instance)
    di, oj = ta.destination[i], ta.origin[j]
    gap_end = ta.departure_s[j] - dh.time_s[di, oj]
    feasible = gap_end >= ta.arrival_s[i] + instance.min_turnaround_s
    parked = ta.parked_energy_j(gap_end - ta.arrival_s[i])
    d0 = dh.energy_j[di, oj] + parked
    power = np.array([c.power_w * c.efficiency for c in instance.chargers] + [0.0])
    cap_soc = np.array([min(b.soc_max, c.cv_threshold_soc) for c in instance.chargers] + [0.0])
    # option A: charger at the arrival terminal
    ca = loc_ch[di]
    ws_a, we_a = ta.arrival_s[i], gap_end
    ok_a = (ca >= 0) & (we_a - ws_a >= min_charge_s)
    # option B: via the depot charger
    cb = np.full_like(ca, loc_ch[depot])
    ws_b = ta.arrival_s[i] + dh.time_s[di, depot]
    we_b = ta.departure_s[j] - dh.time_s[depot, oj]
    ok_b = (cb >= 0) & (di != depot) & (we_b - ws_b >= min_charge_s) & ~ok_a
    charger = np.where(ok_a, ca, np.where(ok_b, cb, -1))
    return {
        "feasible": feasible,
        "dh_energy_j": d0,
        "charger": charger,
        "charge_start_s": np.where(ok_a, ws_a, np.where(ok_b, ws_b, 0.0)),
        "charge_end_s": np.where(ok_a, we_a, np.where(ok_b, we_b, 0.0)),
        "pre_charge_energy_j": np.where(ok_b, dh.energy_j[di, depot], 0.0),
        "via_energy_j": np.where(ok_b, dh.energy_j[di, depot] + dh.energy_j[depot, oj] + parked, d0),
        "charge_rate_w": power[charger],
        "charge_cap_j": cap_soc[charger] * b.capacity_j,
    }


def all_arcs(instance: Instance, ta: TripArrays, min_charge_s: float, max_gap_s: float | None) -> dict:
    """All time-feasible connections (optionally only gaps <= ``max_gap_s``) as arrays, plus src/dst."""
    n = len(ta.departure_s)
    i, j = np.nonzero(ta.departure_s[None, :] > ta.arrival_s[:, None] - 1e-9)
    i, j = i[i != j], j[i != j]
    if max_gap_s is not None:
        keep = ta.departure_s[j] - ta.arrival_s[i] <= max_gap_s
        i, j = i[keep], j[keep]
    c = connect(instance, ta, i, j, min_charge_s)
    f = c.pop("feasible")
    out = {k: v[f] for k, v in c.items()}
    out["src"], out["dst"] = i[f], j[f]
    out["n_trips"] = n
    return out


def start_energy_lower_bound(instance: Instance, ta: TripArrays) -> np.ndarray:
    """Least energy a bus may hold when starting each trip: reserve, and arrival above soc_min + buffer [J]."""
    b = instance.fleet.battery
    return np.maximum(b.reserve_soc * b.capacity_j, ta.energy_j + b.soc_min * b.capacity_j + ta.arrival_buffer_j)


def simulate_block(instance: Instance, ta: TripArrays, trips: list[int], charge_s: list[float] | None = None,
                   min_charge_s: float = 0.0) -> tuple[bool, np.ndarray, list[str]]:
    """Energy at the start of each trip of a block under the linear planning model.

    Parameters
    ----------
    trips : trip indices in driving order.
    charge_s : charging time [s] on each connection (len(trips) - 1); None charges for the full window.

    Returns
    -------
    feasible, start energies [J], list of violation messages.
    """
    b = instance.fleet.battery
    cap = b.capacity_j
    lb = start_energy_lower_bound(instance, ta)
    tol = ENERGY_TOL_FRACTION * cap  # solver feasibility tolerance, about 1 kJ for a 288 kWh pack
    problems: list[str] = []
    e = b.initial_soc * cap - ta.pullout_energy_j[trips[0]]
    starts = []
    for k, i in enumerate(trips):
        starts.append(e)
        if e < lb[i] - tol:
            problems.append(f"trip index {i} starts with {e / cap:.3f} soc below its bound {lb[i] / cap:.3f}")
        e_end = e - ta.energy_j[i]
        if k + 1 == len(trips):
            break
        j = trips[k + 1]
        c = connect(instance, ta, np.array([i]), np.array([j]), min_charge_s)
        if not c["feasible"][0]:
            problems.append(f"connection {i}->{j} is not time-feasible")
        window = c["charge_end_s"][0] - c["charge_start_s"][0] if c["charger"][0] >= 0 else 0.0
        dur = window if charge_s is None else charge_s[k]
        if dur > 0 and c["charger"][0] < 0:
            problems.append(f"connection {i}->{j} has no charging opportunity")
            dur = 0.0
        if dur > window + WINDOW_TOL_S:
            problems.append(f"connection {i}->{j} charges {dur:.0f} s in a {window:.0f} s window")
        if dur > 0:
            mid = e_end - c["pre_charge_energy_j"][0]
            if mid < b.soc_min * cap - tol:
                problems.append(f"connection {i}->{j} reaches the charger below soc_min")
            added = min(c["charge_rate_w"][0] * dur, max(c["charge_cap_j"][0] - mid, 0.0))
            if charge_s is None and added <= c["via_energy_j"][0] - c["dh_energy_j"][0]:
                e = e_end - c["dh_energy_j"][0]  # a detour that gains nothing is not taken
            else:
                e = e_end - c["via_energy_j"][0] + added
        else:
            e = e_end - c["dh_energy_j"][0]
    return not problems, np.array(starts), problems
