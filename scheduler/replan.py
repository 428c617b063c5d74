r"""One dynamic re-plan: staged assignment of available buses to upcoming trips (pure, vectorised).

Trips in the horizon are taken in departure order in stages (all trips departing within
``stage_window_s`` of the stage's first trip, at most one per bus). For a stage, every bus b has a
predicted state (ready time r_b, location l_b, energy e_b) and every trip t (departure d_t, origin o_t,
destination, predicted energy \hat E_t, duration \hat T_t). With deadhead time/energy h, g:

    a_bt = r_b + h(l_b, o_t);  late_bt = max(0, a_bt - d_t);  wait_bt = max(0, d_t - a_bt)
    gain_bt = min(P_b eta wait_bt, max(cap - e_b, 0))   (charging where the bus stands, CC part only)
    s_bt = e_b + gain_bt - g(l_b, o_t)                  (energy at departure)
    feasible iff s_bt >= reserve*C, s_bt - \hat E_t >= (soc_min + buffer)*C, late_bt <= max_late_s
    cost_bt = w_late late + w_dh h + w_spare [b unused spare] + w_swap [b != incumbent(t)]
              - w_charge gain/C + w_strand P(strand)_bt
    P(strand)_bt = Phi(-(s_bt - \hat E_t - soc_min C) / sigma_t)   (only with w_strand > 0)

With ``hold_to_charge`` a bus that stands where it can charge may also take a trip it is short
of energy for by holding the departure while it charges the deficit (static's hold rule,
:mod:`scheduler.static_dispatch`):

    need_bt = max(reserve*C, \hat E_t + (soc_min + buffer)*C);  deficit_bt = max(need_bt - s_bt, 0)
    hold_bt = deficit_bt / (P_b eta)   (infinite where the bus cannot charge, or above cap)
    late_bt += hold_bt;  gain_bt += deficit_bt;  s_bt = need_bt where deficit_bt > 0

so the trip departs ``hold_bt`` later and pays for it in lateness like any late bus.

The last term is the expected cost of a stranding: the trip's energy is taken as normal with mean
\hat E_t and standard deviation sigma_t, so a bus that would arrive just above the floor costs
more than one with headroom, and a larger fleet buys safety instead of idle buses.

scipy.optimize.linear_sum_assignment solves each stage (infeasible pairs cost ``BIG`` and are
dropped), then assigned buses move on: r_b = max(a_bt, d_t) + \hat T_t + tau, l_b = dest_t,
e_b = s_bt - \hat E_t, with tau the minimum turnaround (the caller includes it in r_b of buses
that are on a trip or have just arrived), so the re-plan keeps the same layover rule as the plan.
Trips no bus can take stay unassigned (the dispatcher cancels them when due).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.special import ndtr

BIG = 1e12


@dataclass(frozen=True)
class ReplanWeights:
    late_per_s: float = 10.0
    deadhead_per_s: float = 1.0
    unused_spare: float = 3000.0
    swap: float = 60.0
    charge_per_soc: float = 500.0
    #: cost of one stranding, weighted by its probability (module docstring); 0: no risk term
    strand: float = 0.0


@dataclass(frozen=True, eq=False)
class FleetState:
    """Predicted availability of every bus (arrays of length n_bus)."""

    ready_s: np.ndarray
    location: np.ndarray
    energy_j: np.ndarray
    charge_rate_w: np.ndarray
    unused_spare: np.ndarray
    available: np.ndarray


@dataclass(frozen=True, eq=False)
class UpcomingTrips:
    departure_s: np.ndarray
    origin: np.ndarray
    destination: np.ndarray
    energy_j: np.ndarray
    duration_s: np.ndarray
    incumbent: np.ndarray
    #: standard deviation of each trip's energy [J]; needed only with ``weights.strand > 0``
    energy_sd_j: np.ndarray | None = None


def replan(fs: FleetState, up: UpcomingTrips, dh_time_s: np.ndarray, dh_energy_j: np.ndarray,
           capacity_j: float, soc_min: float, reserve_soc: float, charge_cap_soc: float,
           buffer_soc: float = 0.02, max_late_s: float = 900.0, stage_window_s: float = 900.0,
           weights: ReplanWeights = ReplanWeights(), min_turnaround_s: float = 0.0,
           hold_to_charge: bool = False) -> np.ndarray:
    """Bus index for every upcoming trip (-1 = unassigned); see module docstring."""
    ready = fs.ready_s.astype(float).copy()
    loc = fs.location.copy()
    e = fs.energy_j.astype(float).copy()
    spare = fs.unused_spare.copy()
    n_bus = len(ready)
    order = np.argsort(up.departure_s, kind="stable")
    out = np.full(len(order), -1)
    cap = charge_cap_soc * capacity_j
    bus_ids = np.arange(n_bus)
    p = 0
    while p < len(order):
        q = p
        while q < len(order) and q - p < n_bus and up.departure_s[order[q]] < up.departure_s[order[p]] + stage_window_s:
            q += 1
        T = order[p:q]
        p = q
        o = up.origin[T]
        h = dh_time_s[loc[:, None], o[None, :]]
        arrive = ready[:, None] + h
        dep = up.departure_s[T][None, :]
        late = np.maximum(arrive - dep, 0.0)
        wait = np.maximum(dep - arrive, 0.0)
        gain = np.minimum(fs.charge_rate_w[:, None] * wait, np.maximum(cap - e, 0.0)[:, None])
        start = e[:, None] + gain - dh_energy_j[loc[:, None], o[None, :]]
        if hold_to_charge:
            need = np.maximum(reserve_soc * capacity_j, up.energy_j[T] + (soc_min + buffer_soc) * capacity_j)[None, :]
            deficit = np.maximum(need - start, 0.0)
            rate = fs.charge_rate_w[:, None]
            can = (rate > 0.0) & (e[:, None] + gain + deficit <= cap)
            hold = np.where(deficit > 0.0, np.where(can, deficit / np.where(rate > 0.0, rate, 1.0), np.inf), 0.0)
            late = np.maximum(arrive - dep, 0.0) + hold
            gain = gain + np.where(np.isfinite(hold), deficit, 0.0)
            start = np.where(np.isfinite(hold), np.maximum(start, need), start)
        else:
            hold = np.zeros_like(late)
        end = start - up.energy_j[T][None, :]
        feas = ((start >= reserve_soc * capacity_j) & (end >= (soc_min + buffer_soc) * capacity_j)
                & (late <= max_late_s) & fs.available[:, None])
        w = weights
        cost = (w.late_per_s * late + w.deadhead_per_s * h + w.unused_spare * spare[:, None]
                + w.swap * (bus_ids[:, None] != up.incumbent[T][None, :]) - w.charge_per_soc * gain / capacity_j)
        if w.strand > 0.0:
            if up.energy_sd_j is None:
                raise ValueError("weights.strand > 0 needs UpcomingTrips.energy_sd_j")
            headroom = end - soc_min * capacity_j
            cost = cost + w.strand * ndtr(-headroom / np.maximum(up.energy_sd_j[T], 1.0)[None, :])
        cost = np.where(feas, cost, BIG)
        r, c = linear_sum_assignment(cost)
        ok = cost[r, c] < BIG
        r, c = r[ok], c[ok]
        out[T[c]] = r
        ready[r] = np.maximum(arrive[r, c], dep[0, c]) + hold[r, c] + up.duration_s[T[c]] + min_turnaround_s
        loc[r] = up.destination[T[c]]
        e[r] = end[r, c]
        spare[r] = False
    return out


def greedy_assign(fs: FleetState, up: UpcomingTrips, dh_time_s: np.ndarray, dh_energy_j: np.ndarray,
                  capacity_j: float, soc_min: float, reserve_soc: float, max_late_s: float = 900.0) -> np.ndarray:
    """Baseline for benchmarks: each trip in departure order to the feasible bus ready earliest."""
    ready = fs.ready_s.astype(float).copy()
    loc = fs.location.copy()
    e = fs.energy_j.astype(float).copy()
    out = np.full(len(up.departure_s), -1)
    for t in np.argsort(up.departure_s, kind="stable"):
        arrive = ready + dh_time_s[loc, up.origin[t]]
        start = e - dh_energy_j[loc, up.origin[t]]
        ok = (fs.available & (start >= reserve_soc * capacity_j)
              & (start - up.energy_j[t] >= soc_min * capacity_j) & (arrive - up.departure_s[t] <= max_late_s))
        if not ok.any():
            continue
        b = int(np.argmin(np.where(ok, arrive, np.inf)))
        out[t] = b
        ready[b] = max(arrive[b], up.departure_s[t]) + up.duration_s[t]
        loc[b] = up.destination[t]
        e[b] = start[b] - up.energy_j[t]
    return out
