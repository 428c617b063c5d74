"""The LP (column-generation) lower bound on the fleet of a static plan.

The set-covering relaxation of vehicle scheduling: every energy-feasible block is a column, the
fleet is at least the LP optimum of min sum x_p, sum_{p covers i} x_p >= 1, x >= 0. The columns
are priced by a dynamic programme over every connection :func:`scheduler.connections.connect`
makes time-feasible, with the energy at each trip's start rounded up to a grid: a relaxation of
the planning model (the rounding only ever adds energy), so the bound holds for every plan
:func:`scheduler.plan.check_plan` accepts. Unlike the chain bound (:mod:`scheduler.bounds`),
which looks at one window of departures at a time, it weighs every trip of the day at once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import highspy
import numba
import numpy as np

from scheduler.bounds import EnergyLimits, _ArcTable
from scheduler.connections import TripArrays
from scheduler.model import Instance

#: energy grid of the pricing programme [J] (0.25 kWh)
ENERGY_STEP_J = 0.25 * 3.6e6
#: columns added per pricing round, at most
COLUMNS_PER_ROUND = 300
#: columns beyond the singletons whose reduced cost exceeds this are dropped when the master is large
PRUNE_REDUCED_COST = 0.2


@dataclass(frozen=True)
class LpBound:
    """Result of :func:`lp_bound`.

    Attributes
    ----------
    value : int, the fleet lower bound, ceil(lp_lower).
    lp_lower : the best Lagrangian (Farley) lower bound on the LP optimum found [buses].
    lp_upper : the restricted master's last optimum [buses]: an upper bound on the optimum of
        the LP it approaches (the covering LP, or with ``groups`` the grouped one), so the
        bound cannot rise above ceil(lp_upper) with these rows.
    converged : True when no column prices out (then lp_lower == lp_upper up to tolerance).
    rounds : pricing rounds run.
    columns : columns in the restricted master at the end.
    seconds : wall time [s].
    """

    value: int
    lp_lower: float
    lp_upper: float
    converged: bool
    rounds: int
    columns: int
    seconds: float


@numba.njit(cache=True)
def _price(order, at, src, dh, pre, via, gain, capc, can, energy, floor, start, y, g0, step, n_grid,
           soc_min_j):  # pragma: no cover - compiled
    """Best dual value of a chain ending at each trip, per grid level of its start energy.

    value[j, m]: the most sum of y over a chain whose (rounded-up) energy at the start of its
    last trip j is g0 + m step; -inf where none, or where a label with more energy at j has at
    least as much value (it dominates: every continuation of the lesser label is open to it).
    pred_i / pred_m: the previous trip and level of each kept label."""
    n = energy.size
    value = np.full((n, n_grid), -np.inf)
    pred_i = np.full((n, n_grid), -1, dtype=np.int64)
    pred_m = np.full((n, n_grid), -1, dtype=np.int64)
    first = np.zeros(n + 1, dtype=np.int64)  # kept labels of trip j: lab_*[first[j]:last[j]]
    last = np.zeros(n + 1, dtype=np.int64)
    lab_m = np.empty(n * n_grid, dtype=np.int64)
    lab_v = np.empty(n * n_grid)
    top = 0
    for jj in range(n):
        j = order[jj]
        m0 = int(math.ceil((start[j] - g0) / step - 1e-9))
        if 0 <= m0 and g0 + m0 * step >= floor[j]:
            m0 = min(m0, n_grid - 1)
            value[j, m0] = y[j]
        for a in range(at[j], at[j + 1]):
            i = src[a]
            for q in range(first[i], last[i]):
                k = lab_m[q]
                v = lab_v[q] + y[j]
                e_end = g0 + k * step - energy[i]
                new = e_end - dh[a]
                mid = e_end - pre[a]
                if can[a] and mid >= soc_min_j:
                    charged = e_end - via[a] + min(gain[a], max(capc[a] - mid, 0.0))
                    new = max(new, charged)
                m = int(math.ceil((new - g0) / step - 1e-9))
                if m < 0:
                    continue
                m = min(m, n_grid - 1)
                if g0 + m * step < floor[j]:
                    continue
                if v > value[j, m]:
                    value[j, m] = v
                    pred_i[j, m] = i
                    pred_m[j, m] = k
        first[j] = top
        best = -np.inf
        for m in range(n_grid - 1, -1, -1):  # keep the Pareto front: more energy or more value
            if value[j, m] > best:
                best = value[j, m]
                lab_m[top] = m
                lab_v[top] = best
                top += 1
            else:
                value[j, m] = -np.inf
        last[j] = top
    return value, pred_i, pred_m


def _backtrack(j: int, m: int, pred_i: np.ndarray, pred_m: np.ndarray) -> list[int]:
    chain = []
    while j >= 0:
        chain.append(j)
        j, m = int(pred_i[j, m]), int(pred_m[j, m])
    return chain[::-1]


class _Master:
    """The restricted master LP over the columns found so far, rows aggregated by trip group.

    min sum x_p  s.t.  sum_p c_{p,s} x_p >= n_s for every group s, x >= 0, with c_{p,s} the
    trips of group s on column p and n_s the group's trips; with one group per trip this is
    the covering LP itself, with coarser groups a relaxation of it (every cover satisfies the
    sums), whose duals are the covering duals restricted to be equal within a group.
    HiGHS keeps its basis between solves, so a round re-optimises from the last one (scipy's
    linprog cannot warm-start: there the master took over 90 % of the time)."""

    def __init__(self, groups: np.ndarray) -> None:
        self.groups = groups
        self.seen: set[tuple[int, ...]] = set()
        self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.h.setOptionValue("presolve", "off")  # keep the warm start: presolve would drop the basis
        n_rows = int(groups.max()) + 1
        rhs = np.bincount(groups, minlength=n_rows).astype(float)
        self.h.addRows(n_rows, rhs, np.full(n_rows, highspy.kHighsInf), 0, np.zeros(0, np.int32),
                       np.zeros(0, np.int32), np.zeros(0))
        self.pending: list[tuple[np.ndarray, np.ndarray]] = []
        self.keys: list[tuple[int, ...]] = []  # the master's columns in order
        self.kept = 0  # the first columns are never pruned (the singletons: always feasible)

    def __len__(self) -> int:
        return len(self.seen)

    def add(self, chain: list[int]) -> bool:
        rows, counts = np.unique(self.groups[chain], return_counts=True)
        key = tuple(rows.tolist() + counts.tolist())
        if key in self.seen:
            return False
        self.seen.add(key)
        self.keys.append(key)
        self.pending.append((rows.astype(np.int32), counts.astype(float)))
        return True

    def solve(self) -> tuple[float, np.ndarray]:
        """Optimum [buses] and the duals y >= 0 per trip (its group's)."""
        if self.pending:
            k = len(self.pending)
            starts = np.cumsum([0] + [r.size for r, _ in self.pending[:-1]]).astype(np.int32)
            rows = np.concatenate([r for r, _ in self.pending])
            vals = np.concatenate([c for _, c in self.pending])
            self.h.addCols(k, np.ones(k), np.zeros(k), np.full(k, highspy.kHighsInf), rows.size, starts,
                           rows, vals)
            self.pending = []
        self.h.run()
        if self.h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            raise RuntimeError(f"restricted master LP: {self.h.modelStatusToString(self.h.getModelStatus())}")
        dual = np.maximum(np.asarray(self.h.getSolution().row_dual), 0.0)
        return float(self.h.getInfo().objective_function_value), dual[self.groups]


    def prune(self, reduced_cost: float) -> int:
        """Drop the columns (past the kept ones) whose reduced cost at the last optimum exceeds
        ``reduced_cost``; they may be priced in again. Returns how many were dropped."""
        d = np.asarray(self.h.getSolution().col_dual)
        drop = np.nonzero(d > reduced_cost)[0]
        drop = drop[drop >= self.kept].astype(np.int32)
        if drop.size:
            self.h.deleteCols(drop.size, drop)
            gone = set(drop.tolist())
            self.seen.difference_update(self.keys[k] for k in gone)
            self.keys = [key for k, key in enumerate(self.keys) if k not in gone]
        return int(drop.size)


def time_groups(departure_s: np.ndarray, width_s: float) -> np.ndarray:
    """Trip groups by departure time: consecutive bands of ``width_s`` [s] from the first."""
    band = np.floor((departure_s - departure_s.min()) / width_s).astype(np.int64)
    return np.unique(band, return_inverse=True)[1].astype(np.int64)


def lp_bound(instance: Instance, ta: TripArrays, min_charge_s: float, blocks: list[list[int]] = (),
             energy_step_j: float = ENERGY_STEP_J, max_rounds: int = 500,
             time_limit_s: float = 600.0, columns_per_round: int = COLUMNS_PER_ROUND,
             smoothing: float = 0.8, groups: np.ndarray | None = None,
             prune_above: int = 5000) -> LpBound:
    r"""Fleet lower bound from the LP relaxation of set covering, by column generation.

    Parameters
    ----------
    instance : the day.
    ta : trip arrays with the plan's planning energies, arrival buffer and parked draw.
    min_charge_s : shortest charging window that counts [s].
    blocks : known feasible blocks (trip-index lists) to start the master with, e.g. a plan's.
    energy_step_j : energy grid of the pricing programme [J]; coarser is faster and weaker.
    max_rounds, time_limit_s : budget [rounds, s]; the bound is valid whenever it stops.
    columns_per_round : most columns added per round (the best chain ending at each trip).
    smoothing : Wentges' dual smoothing, 0 (off) to < 1: price at alpha centre + (1 - alpha) y.
    groups : optional trip -> row group (e.g. :func:`time_groups`): the master's rows are
        summed within a group, so its duals are equal within it. Fewer rows converge much
        faster; the bound stays valid and is weaker.
    prune_above : columns in the master above which those with reduced cost above
        ``PRUNE_REDUCED_COST`` are dropped after each solve (they may be priced in again).

    Returns
    -------
    LpBound; ``value`` = ceil(lp_lower) <= the fleet of every plan check_plan accepts.

    Notes
    -----
    With y >= 0 the duals of the restricted master (optimum z = sum y) and
    M = max over all columns of sum_{i in p} y_i, y / M is feasible for the dual of the full LP,
    so (Farley's bound)

    .. math:: z_{LP} \ge \frac{\sum_i y_i}{\max(M, 1)} ,

    valid at every round, and z_LP <= the least fleet. M comes from the pricing programme, the
    dynamic programme of :func:`scheduler.bounds.longest_chains` with dual values in place of
    counts and one label per (trip, energy level): the energy after a connection never falls as
    the energy before it rises, so rounding the start energy of each trip up to the grid
    g0 + m step only adds chains (those within the rounding of the floor), and M over-estimates
    the true maximum, which keeps the bound valid. A chain begins with the pull-out energy
    (it is its block's start); the checks take check_plan's tolerances in the lenient direction,
    and charger plugs are ignored, as in the chain bound. The master's columns are chains of the
    rounded programme (a superset of the feasible blocks), so its optimum over all of them is
    at most the least fleet too. With ``groups`` the duals are y_i = mu_g(i) of the grouped
    master, still >= 0, and the same bound holds.
    """
    if not energy_step_j > 0 or not 0 <= smoothing < 1 or columns_per_round < 1:
        raise ValueError("lp_bound: energy_step_j must be > 0, smoothing in [0, 1), columns_per_round >= 1")
    t0 = time.perf_counter()
    lim = EnergyLimits.of(instance, ta)  # the chain bound's checks, exactly
    g0 = float(lim.floor_j.min())
    n_grid = int(math.ceil((lim.top_j - g0) / energy_step_j)) + 1
    arcs = _ArcTable.build(instance, ta, min_charge_s)
    order = np.lexsort((ta.arrival_s, ta.departure_s))
    cols = (arcs.src, arcs.dh_energy_j[:, 0], arcs.pre_charge_energy_j[:, 0], arcs.via_energy_j[:, 0],
            arcs.gain_j[:, 0], arcs.charge_cap_j[:, 0], arcs.can_charge[:, 0])
    n = ta.energy_j.size
    master = _Master(np.arange(n) if groups is None else np.asarray(groups, dtype=np.int64))
    for j in range(n):
        master.add([j])
    master.kept = len(master)
    for block in blocks:
        master.add(list(block))
    price_args = (order, arcs.at, *cols, ta.energy_j, lim.floor_j, lim.pull_j)
    grid = (g0, energy_step_j, n_grid, lim.soc_min_j)
    best_lower, upper, converged, rounds = 0.0, float(n), False, 0
    center = np.zeros(n)  # the best dual found, scaled feasible (Wentges' stability centre)
    while rounds < max_rounds and time.perf_counter() - t0 < time_limit_s:
        upper, y = master.solve()
        if len(master) > prune_above:
            master.prune(PRUNE_REDUCED_COST)
        alpha, added = smoothing, 0
        while added == 0 and rounds < max_rounds:
            pi = alpha * center + (1.0 - alpha) * y
            value, pred_i, pred_m = _price(*price_args, pi, *grid)
            rounds += 1
            per_trip = value.max(axis=1)
            big = max(float(per_trip.max()), 1.0)
            if pi.sum() / big > best_lower:
                best_lower, center = float(pi.sum()) / big, pi / big
            for j in np.argsort(-per_trip)[:columns_per_round]:
                chain = _backtrack(int(j), int(np.argmax(value[j])), pred_i, pred_m)
                if y[chain].sum() > 1.0 + 1e-9:  # prices out against the master's own duals
                    added += master.add(chain)
            if added == 0 and alpha == 0.0:  # nothing new prices out against y itself
                converged = big <= 1.0 + 1e-6  # else only columns the master has (its tolerance)
                break
            alpha = 0.0 if alpha < 0.05 else alpha / 2  # a mispricing: move towards y
        if added == 0 or math.ceil(best_lower - 1e-6) >= math.ceil(upper - 1e-6):
            break
    if converged:
        best_lower = max(best_lower, upper)
    return LpBound(value=max(1, math.ceil(best_lower - 1e-6)), lp_lower=best_lower, lp_upper=upper,
                   converged=converged, rounds=rounds, columns=len(master),
                   seconds=time.perf_counter() - t0)
