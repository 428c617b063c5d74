"""Lower bounds on the fleet size of a static plan.

* overlap: every bus holds a trip i during ``[dep_i, arr_i + min_turnaround)``, so the fleet is at
  least the largest number of such intervals covering one instant.
* energy: with k buses, total trip energy E <= k*U + Q where U = (initial_soc - soc_min)*C is the
  usable energy a bus starts with and Q the energy all chargers can add. Q is bounded both by the
  charger plugs, Q <= sum_c points_c*P_c*eta_c*T, and by buses not charging while driving,
  Q <= P_max*eta*(k*T - D) with D the total driving time and T the service span. Hence
  k >= (E - Q_plugs)/U and k >= (E + P*D)/(U + P*T).
* chain: every bus drives one block, so within a window of departure times a bus serves at
  most the longest chain of the window's trips that one bus can drive under the planning
  model's energy and charging rules (:func:`longest_chains`); the fleet is at least the
  window's trip count over that length (:func:`chain_bound`). It counts the charging time and
  the battery's charge cap that the energy bound ignores.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scheduler.connections import (ENERGY_TOL_FRACTION, WINDOW_TOL_S, TripArrays, all_arcs,
                                   start_energy_lower_bound)
from scheduler.model import Instance
from scheduler.plan import FleetLowerBound

#: window starts of the chain bound beyond the first departure, as fractions of the service span
CHAIN_WINDOW_STARTS = (0.25, 0.5, 0.75)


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


@dataclass(frozen=True, eq=False)
class _ArcTable:
    """Every time-feasible connection, sorted by its next trip, with the columns the chain
    programme needs (energies [J], rates [W], windows [s]); arcs into trip j are
    ``at[j]:at[j + 1]``."""

    src: np.ndarray
    at: np.ndarray
    dh_energy_j: np.ndarray
    pre_charge_energy_j: np.ndarray
    via_energy_j: np.ndarray
    gain_j: np.ndarray  # the CC rate times the whole window (plus check_plan's slack) [J]
    charge_cap_j: np.ndarray
    can_charge: np.ndarray

    @classmethod
    def build(cls, instance: Instance, ta: TripArrays, min_charge_s: float) -> "_ArcTable":
        arcs = all_arcs(instance, ta, min_charge_s, None)
        by_dst = np.argsort(arcs["dst"], kind="stable")
        col = {k: arcs[k][by_dst][:, None] for k in ("dh_energy_j", "pre_charge_energy_j", "via_energy_j",
                                                     "charge_cap_j")}
        window_s = (arcs["charge_end_s"] - arcs["charge_start_s"])[by_dst] + WINDOW_TOL_S
        return cls(arcs["src"][by_dst], np.searchsorted(arcs["dst"][by_dst], np.arange(ta.energy_j.size + 1)),
                   gain_j=(arcs["charge_rate_w"][by_dst] * window_s)[:, None],
                   can_charge=(arcs["charger"][by_dst] >= 0)[:, None], **col)

    def energy_after(self, a: slice, e_end_j: np.ndarray, soc_min_j: float) -> np.ndarray:
        """Most energy at the start of each arc's next trip from ``e_end_j`` [J] (rows: arcs a).

        The better of not charging and charging the whole window: the energy added,
        min(r W, max(cap - mid, 0)), never falls with the duration, so the whole window is the
        most a slot on the arc can give; charging needs the bus at the charger with soc_min."""
        plain = e_end_j - self.dh_energy_j[a]
        mid = e_end_j - self.pre_charge_energy_j[a]
        added = np.minimum(self.gain_j[a], np.maximum(self.charge_cap_j[a] - mid, 0.0))
        charged = np.where(self.can_charge[a] & (mid >= soc_min_j), e_end_j - self.via_energy_j[a] + added, -np.inf)
        return np.maximum(plain, charged)


@dataclass(frozen=True, eq=False)
class EnergyLimits:
    """The energies the chain and LP bounds check a chain against [J], lenient by check_plan's
    tolerance: the least start energy of each trip (``floor_j``), the least energy to charge
    (``soc_min_j``), a block's start energy when it begins with each trip (``pull_j``) and the
    most a bus can hold mid-block, max(pull-out energy, charge cap) (``top_j``)."""

    floor_j: np.ndarray
    soc_min_j: float
    pull_j: np.ndarray
    top_j: float

    @classmethod
    def of(cls, instance: Instance, ta: TripArrays) -> "EnergyLimits":
        b = instance.fleet.battery
        tol_j = ENERGY_TOL_FRACTION * b.capacity_j
        pull_j = b.initial_soc * b.capacity_j - ta.pullout_energy_j
        caps = [min(b.soc_max, c.cv_threshold_soc) * b.capacity_j for c in instance.chargers]
        return cls(floor_j=start_energy_lower_bound(instance, ta) - tol_j,
                   soc_min_j=b.soc_min * b.capacity_j - tol_j, pull_j=pull_j,
                   top_j=max([float(pull_j.max())] + caps))


def _timed_chains(arcs: _ArcTable, order: np.ndarray, use: np.ndarray) -> np.ndarray:
    """For each trip of ``use``, the most trips of ``use`` one bus can drive in a row ending
    with it by the timetable alone (no energy); 0 outside ``use``."""
    length = np.zeros(use.size, dtype=int)
    for j in order:
        if use[j]:
            length[j] = 1 + int(length[arcs.src[arcs.at[j]:arcs.at[j + 1]]].max(initial=0))
    return length


def longest_chains(instance: Instance, ta: TripArrays, arcs: _ArcTable, start_energy_j: np.ndarray,
                   use: np.ndarray) -> np.ndarray:
    """For each trip, the most trips of ``use`` one bus can drive in a row ending with it.

    Parameters
    ----------
    instance : the day.
    ta : trip arrays with the planning energies, arrival buffer and parked draw of the plan.
    arcs : every time-feasible connection (``_ArcTable.build`` with the plan's ``min_charge_s``).
    start_energy_j : most energy a bus can have at the start of each trip when the chain
        begins there [J].
    use : boolean mask of the trips that may be part of a chain.

    Returns
    -------
    int array: the longest chain length ending at each trip (0 where none, or not in ``use``).

    Notes
    -----
    A dynamic programme over the trips in departure order (topological: an arc needs
    dep_j >= arr_i > dep_i). ``best[j, c]`` is the most energy a bus can have at the start of
    trip j after driving c - 1 trips of ``use`` before it, over every connection that
    :func:`scheduler.connections.connect` makes time-feasible (any idle gap); charger plugs are
    ignored. Keeping only the most energy per (j, c) loses no chain: the energy after a
    connection, max(e - E_i - D0, e - E_i - Dv + min(r W, max(cap - (e - E_i - Dpre), 0))), never
    falls as e rises, and every check (start energy >= its bound, the charger reached with
    soc_min) holds for more energy if it holds for less. The checks take
    :func:`scheduler.connections.simulate_block`'s tolerances in the lenient direction, so the
    lengths are upper bounds of what any plan that passes :func:`scheduler.plan.check_plan` drives.
    """
    lim = EnergyLimits.of(instance, ta)
    floor_j, soc_min_j = lim.floor_j, lim.soc_min_j
    order = np.lexsort((ta.arrival_s, ta.departure_s))
    timed = _timed_chains(arcs, order, use)
    best = np.full((use.size, int(timed.max(initial=0)) + 1), -np.inf)  # column c: chains of c trips
    for j in order:
        top = timed[j]  # no chain ending at j is longer
        if top == 0:
            continue
        row = best[j, :top + 1]
        if start_energy_j[j] >= floor_j[j]:
            row[1] = start_energy_j[j]
        a = slice(arcs.at[j], arcs.at[j + 1])
        src = arcs.src[a]
        if src.size:
            e_end = best[src, :top] - ta.energy_j[src][:, None]
            row[1:] = np.maximum(row[1:], arcs.energy_after(a, e_end, soc_min_j).max(axis=0))
        row[row < floor_j[j]] = -np.inf
    reach = np.isfinite(best)
    return np.where(reach.any(axis=1), best.shape[1] - 1 - np.argmax(reach[:, ::-1], axis=1), 0)


def _window_bound(departure_s: np.ndarray, chain: np.ndarray) -> int:
    """max over t2 of ceil(n(t2) / m(t2)): n the trips departing by t2, m their longest chain."""
    order = np.argsort(departure_s, kind="stable")
    dep = departure_s[order]
    longest = np.maximum(np.maximum.accumulate(chain[order]), 1)
    count = np.arange(1, dep.size + 1)
    last = np.r_[dep[1:] != dep[:-1], True]  # a window ends after all trips of one departure time
    return int(math.ceil(float(np.max(count[last] / longest[last])) - 1e-9))


def chain_bound(instance: Instance, ta: TripArrays, min_charge_s: float,
                window_starts: tuple[float, ...] = CHAIN_WINDOW_STARTS) -> int:
    r"""Fleet lower bound from the longest chain one bus can drive within windows of the day.

    Parameters
    ----------
    instance : the day.
    ta : trip arrays with the plan's planning energies, arrival buffer and parked draw.
    min_charge_s : shortest charging window that counts [s].
    window_starts : window starts after the first departure, as fractions of the span from the
        first departure to the last arrival.

    Returns
    -------
    int, at least 1: the largest ceil(n_w / m_w) over the windows w = [t1, t2].

    Notes
    -----
    Let w be the trips departing in [t1, t2] and n_w their number. A bus drives one block, in
    which departures strictly increase (a connection needs :math:`dep_j \ge arr_i + \tau >
    dep_i`), so the block's trips in w are consecutive in it: a chain of connections that
    :func:`scheduler.plan.check_plan` accepts, at most m_w long, the longest such chain found by
    :func:`longest_chains`. The blocks cover w exactly once, so

    .. math:: k \, m_w \ge n_w \quad\Rightarrow\quad k \ge \lceil n_w / m_w \rceil .

    For t1 at the first departure a chain is the start of its block, so it begins with the
    pull-out energy initial_soc C - D_pull(j). A later window may begin mid-block, with any
    energy a bus can hold: charging never leaves more than the cap min(soc_max, cv) C (the energy
    added is at most cap - mid and the detour costs D_v >= D_pre), other steps only spend, so a
    chain there begins with max(max_j pull_j, max cap). Every t2 is taken for each t1. Plugs are
    ignored (a relaxation). Unlike the energy bound, a bus here charges only in the windows its
    connections give (an idle gap at a charger, or a depot detour), at the CC rate P eta of the
    planning model, and only up to the cap: the time and the granularity of charging count.
    """
    dep = ta.departure_s
    lim = EnergyLimits.of(instance, ta)
    pull_j, top_j = lim.pull_j, lim.top_j
    first, span = float(dep.min()), float(ta.arrival_s.max() - dep.min())
    arcs = _ArcTable.build(instance, ta, min_charge_s)
    bound = 1
    for t1 in [first] + [first + f * span for f in window_starts]:
        use = dep >= t1
        if not use.any():
            continue
        start_j = pull_j if t1 == first else np.full(dep.size, top_j)
        chains = longest_chains(instance, ta, arcs, start_j, use)
        bound = max(bound, _window_bound(dep[use], chains[use]))
    return bound


def fleet_lower_bound(instance: Instance, energy_j: np.ndarray, ta: TripArrays | None = None,
                      min_charge_s: float = 0.0) -> FleetLowerBound:
    """The overlap and energy bounds, and with ``ta`` the chain bound (else its field is 0)."""
    tt = instance.timetable
    return FleetLowerBound(
        overlap=overlap_bound(tt.column("departure_s"), tt.column("arrival_s"), instance.min_turnaround_s),
        energy=energy_bound(instance, energy_j),
        chain=0 if ta is None else chain_bound(instance, ta, min_charge_s),
    )
