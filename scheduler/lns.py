"""Static plan for real days: charge-aware insertion, then large-neighbourhood search.

Method
------
Large-neighbourhood search (LNS; Shaw 1998; Ropke & Pisinger, Transportation Science 40
(2006) 455-472) as applied to the electric vehicle scheduling problem by Wen, Linde, Ropke,
Mirchandani & Larsen, "An adaptive large neighborhood search heuristic for the electric
vehicle scheduling problem", Computers & Operations Research 76 (2016) 73-83:

1. Construct: insert the trips in departure order (a concurrent scheduler, Bodin et al. 1983),
   each into the position of an existing block where it fits in time (the arcs of
   :func:`scheduler.connections.connect`) and the block stays energy-feasible under the
   linear planning model, its charging re-decided greedily (charge on a connection whenever
   that raises the energy and a plug is free, as :mod:`scheduler.heuristic` does); among the
   feasible insertions the one that adds the least idle time wins; a trip that fits nowhere
   opens a new block from the depot. A block may not end away from a charger with less
   energy than any later trip from there needs (it could never drive on): on an
   energy-tight day this rule, not the search, removes most of the best-fit heuristic's
   excess buses, which run flat at a terminal without a charger.
2. Destroy: either remove k blocks among the shortest (emptying a short block is how the
   fleet shrinks), with, at random, one related block (most trips in the removed trips'
   span); or remove one short block and every trip that departs within a random 1-3 h window
   around one of its trips from all other blocks.
3. Repair: re-insert the removed trips in departure order as in 1, the idle times of the
   candidate positions scaled by random factors (diversification).
4. Accept a plan with fewer buses, or with as many and more concentrated trips (larger sum
   of squared block lengths, which empties short blocks over time), or with a small
   probability any plan with as many buses (a walk on the plateau); else restore.

The charger plugs are a shared resource: every block's slots are held in a per-charger,
per-second count of plugs in use (a conservative discretisation: slots that overlap in time
always share a second), and a slot is taken only where fewer than ``points`` are in use. The
iteration budget (``lns_iterations``) fixes the result for a seed (``lns_seed``);
``lns_time_limit_s`` only cuts a run short on a slow machine; the search also stops once the
fleet reaches the lower bound (:func:`scheduler.bounds.fleet_lower_bound` with the chain bound,
computed once and carried by the plan). The result is the best-fit heuristic's plan where that
has fewer buses. Plans are checked by the independent
:func:`scheduler.plan.check_plan` in the tests.
"""

from __future__ import annotations

import bisect
import dataclasses
import time

import numpy as np

from ecp.errors import InputError
from scheduler.bounds import fleet_lower_bound
from scheduler.connections import TripArrays, connect, start_energy_lower_bound
from scheduler.heuristic import solve_heuristic
from scheduler.model import Instance
from scheduler.plan import Block, ChargingSlot, FleetLowerBound, Plan, StaticPlanConfig, planning_energy

#: relative noise on the idle times that rank the insertions of a repair
_NOISE = 0.5
#: probability of accepting an equal-fleet plan that does not concentrate the trips
_PLATEAU_WALK = 0.05


class _Search:
    """The mutable state of one search: blocks as trip-index lists, charger occupancy."""

    def __init__(self, instance: Instance, config: StaticPlanConfig) -> None:
        self.inst = instance
        self.cfg = config
        b = instance.fleet.battery
        self.cap_j = b.capacity_j
        self.soc_min_j = b.soc_min * b.capacity_j
        self.energy = planning_energy(instance, config.safety_margin)
        self.ta = TripArrays.build(instance, self.energy, config.arrival_buffer_soc, config.parked_power_w)
        self.lb = start_energy_lower_bound(instance, self.ta)
        self.pull = b.initial_soc * b.capacity_j - self.ta.pullout_energy_j
        self.dep = self.ta.departure_s
        self.arr = self.ta.arrival_s
        self.points = [c.points for c in instance.chargers]
        self.end_need_j = _end_need_j(instance, self.ta, self.lb)
        self.arcs: dict[tuple[int, int], tuple | None] = {}
        self.blocks: list[list[int]] = []
        self.slots: list[list[tuple]] = []  # per block: (charger, start, end, added, before)
        self.starts: list[list[float]] = []  # per block: energy at the start of each trip [J]
        # plugs in use per charger and second: a slot [s, e) holds the seconds floor(s) ..
        # ceil(e) - 1, so two slots that overlap in time share a second (never under-counts)
        self.t0_s = int(np.floor(min(self.dep.min(), self.arr.min())))
        horizon = int(np.ceil(max(self.dep.max(), self.arr.max()))) - self.t0_s + 2
        self.occ = np.zeros((len(instance.chargers), horizon), dtype=np.int16)

    # ----------------------------------------------------------------- connections
    def fill_arcs(self, i: np.ndarray, j: np.ndarray) -> None:
        """Compute and cache the connections (i, j) not cached yet (None: not time-feasible)."""
        todo = [(int(a), int(b)) for a, b in zip(i, j) if (int(a), int(b)) not in self.arcs]
        if not todo:
            return
        ii = np.array([p[0] for p in todo])
        jj = np.array([p[1] for p in todo])
        c = connect(self.inst, self.ta, ii, jj, self.cfg.min_charge_s)
        ok = c["feasible"] & (self.dep[jj] >= self.arr[ii])
        cols = [c[k].tolist() for k in ("dh_energy_j", "charger", "charge_start_s", "charge_end_s",
                                        "pre_charge_energy_j", "via_energy_j", "charge_rate_w",
                                        "charge_cap_j")]
        for n, key in enumerate(todo):
            self.arcs[key] = tuple(col[n] for col in cols) if ok[n] else None

    def arc(self, i: int, j: int):
        if (i, j) not in self.arcs:
            self.fill_arcs(np.array([i]), np.array([j]))
        return self.arcs[(i, j)]

    # ----------------------------------------------------------------- energy
    def plug_free(self, charger: int, s: float, e: float) -> bool:
        """Fewer than ``points`` slots overlap [s, e) at every instant."""
        return int(self.occ[charger, self._seconds(s, e)].max()) < self.points[charger]

    def _seconds(self, s: float, e: float) -> slice:
        """The occupancy columns of the slot [s, e): at least one."""
        lo = int(np.floor(s)) - self.t0_s
        return slice(lo, max(int(np.ceil(e)) - self.t0_s, lo + 1))

    def _mark(self, slots, delta: int) -> None:
        for ch, s, e, _, _ in slots:
            self.occ[ch, self._seconds(s, e)] += delta

    def simulate(self, trips: list[int], strand: bool = True, start: int = 0,
                 energy_j: float | None = None):
        """Start energies [J] and slots of a block with greedy charging, or None if infeasible.

        With ``strand`` a block is also refused if its bus ends away from a charger with less
        than any later trip from there needs (it could only be used again after a detour to
        the depot). The slots are marked in the occupancy; the caller has removed the block's
        own earlier slots. With ``start`` > 0 the simulation begins at that trip with
        ``energy_j`` [J] (an unchanged prefix); the energies returned are from there on."""
        e = float(self.pull[trips[0]]) if energy_j is None else energy_j
        starts, slots = [], []
        for k in range(start, len(trips)):
            i = trips[k]
            if e < self.lb[i]:
                self.release(slots)
                return None
            starts.append(e)
            if k + 1 == len(trips):
                break
            a = self.arc(i, trips[k + 1])
            if a is None:
                self.release(slots)
                return None
            dh, ch, cs, ce, pre, via, rate, cap = a
            e_end = e - float(self.energy[i])
            e = e_end - dh
            if ch >= 0 and e_end - pre >= self.soc_min_j:
                added = min(rate * (ce - cs), max(cap - (e_end - pre), 0.0))
                e_ch = e_end - via + added
                if e_ch > e and added > 0.0:
                    end = cs + added / rate
                    if self.plug_free(ch, cs, end):
                        slots.append((ch, cs, end, added, trips[k + 1]))
                        self.occ[ch, self._seconds(cs, end)] += 1
                        e = e_ch
        last = trips[-1]
        if strand and e - self.energy[last] < self.end_need_j[last]:
            self.release(slots)  # stranded: can neither charge nor drive on where it ends
            return None
        return starts, slots

    def release(self, slots) -> None:
        self._mark(slots, -1)

    def hold(self, slots) -> None:
        self._mark(slots, 1)

    def try_block(self, trips: list[int]):
        """Simulate ``trips`` with the occupancy as it is; leaves no trace (slots released)."""
        out = self.simulate(trips)
        if out is not None:
            self.release(out[1])
        return out

    # ----------------------------------------------------------------- moves
    def insert(self, j: int, rng: np.random.Generator | None = None) -> None:
        """Insert trip j where it adds the least idle time and stays feasible, else open a block.

        With ``rng`` the idle times are scaled by random factors in [1, 1 + :data:`_NOISE`)
        first (the repair's diversification)."""
        cands = []
        for b, trips in enumerate(self.blocks):
            p = bisect.bisect_left(trips, self.dep[j], key=self.dep.__getitem__)
            cands.append((b, p, trips[p - 1] if p > 0 else -1, trips[p] if p < len(trips) else -1))
        pre = [(c[2], j) for c in cands if c[2] >= 0]
        post = [(j, c[3]) for c in cands if c[3] >= 0]
        pairs = pre + post
        if pairs:
            self.fill_arcs(np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))
        ranked = []
        for b, p, before, after in cands:
            if before >= 0 and self.arcs[(before, j)] is None:
                continue
            if after >= 0 and self.arcs[(j, after)] is None:
                continue
            idle_in = self.dep[j] - self.arr[before] if before >= 0 else 0.0
            if rng is not None:
                idle_in *= 1.0 + _NOISE * float(rng.random())
            ranked.append((idle_in, b, p))
        ranked.sort()
        for _, b, p in ranked:
            if p > 0 and self._start_bound_j(b, p, j) < self.lb[j]:
                continue  # even the most charging cannot bring the bus up to trip j
            if self._insert_at(b, p, j):
                return
        out = self.simulate([j], strand=False)
        if out is None:
            raise InputError(f"trip {self.inst.timetable.trips[j].trip_id}: cannot be served even by "
                             "a fresh bus from the depot")
        self.blocks.append([j])
        self.starts.append(out[0])
        self.slots.append(out[1])

    def _start_bound_j(self, b: int, p: int, j: int) -> float:
        """Most energy the bus of block b can have at the start of j after its trip p-1 [J]."""
        before = self.blocks[b][p - 1]
        dh, ch, cs, ce, pre, via, rate, cap = self.arcs[(before, j)]
        e_end = self.starts[b][p - 1] - float(self.energy[before])
        best = e_end - dh
        if ch >= 0 and e_end - pre >= self.soc_min_j:
            best = max(best, e_end - via + min(rate * (ce - cs), max(cap - (e_end - pre), 0.0)))
        return best

    def _insert_at(self, b: int, p: int, j: int) -> bool:
        """Put trip j at position p of block b if the block stays feasible; re-simulates from
        the trip before p (the prefix, its energies and slots, are unchanged)."""
        old = self.blocks[b]
        trips = old[:p] + [j] + old[p:]
        prefix = set(old[1:p])
        keep = [x for x in self.slots[b] if x[4] in prefix]
        redo = [x for x in self.slots[b] if x[4] not in prefix]
        self.release(redo)
        start = max(p - 1, 0)
        out = self.simulate(trips, start=start, energy_j=self.starts[b][start] if p > 0 else None)
        if out is None:
            self.hold(redo)
            return False
        self.blocks[b] = trips
        self.starts[b] = self.starts[b][:start] + out[0]
        self.slots[b] = keep + out[1]
        return True

    def snapshot(self):
        return (tuple([list(x) for x in part] for part in (self.blocks, self.starts, self.slots))
                + (self.occ.copy(),))

    def restore(self, snap) -> None:
        self.blocks, self.starts, self.slots = ([list(x) for x in part] for part in snap[:3])
        self.occ = snap[3].copy()

    def destroy(self, rng: np.random.Generator, k: int) -> list[int]:
        """Remove k blocks (short ones, one related at random); return their trips."""
        order = sorted(range(len(self.blocks)), key=lambda b: (len(self.blocks[b]), b))
        pool = order[:max(k, min(len(order), 3 * k))]
        pick = set(int(x) for x in rng.choice(pool, size=min(k, len(pool)), replace=False))
        if rng.random() < 0.5 and len(pick) < len(self.blocks):
            trips = [t for b in pick for t in self.blocks[b]]
            lo, hi = min(self.dep[t] for t in trips), max(self.arr[t] for t in trips)
            rest = [b for b in range(len(self.blocks)) if b not in pick]
            near = max(rest, key=lambda b: (sum(lo <= self.dep[t] <= hi for t in self.blocks[b]), -b))
            pick.add(near)
        return self._remove(pick)

    def _remove(self, pick) -> list[int]:
        removed = []
        for b in sorted(pick, reverse=True):
            removed += self.blocks.pop(b)
            self.starts.pop(b)
            self.release(self.slots.pop(b))
        return removed

    def destroy_window(self, rng: np.random.Generator) -> list[int]:
        """Remove one short block and every trip departing within 1-3 h around one of its
        trips from the other blocks (a block left infeasible goes as a whole); return them."""
        order = sorted(range(len(self.blocks)), key=lambda b: (len(self.blocks[b]), b))
        victim = int(rng.choice(order[:3]))
        centre = self.dep[int(rng.choice(self.blocks[victim]))]
        half = 0.5 * float(rng.uniform(3600.0, 3 * 3600.0))
        lo, hi = centre - half, centre + half
        removed = self._remove([victim])
        broken = []
        for b, trips in enumerate(self.blocks):
            keep = [t for t in trips if not lo <= self.dep[t] < hi]
            if len(keep) == len(trips):
                continue
            self.release(self.slots[b])
            out = self.simulate(keep) if keep else None
            if out is None:
                # the whole block goes: _remove returns all its trips, once
                broken.append(b)
                self.slots[b] = []
                continue
            removed += [t for t in trips if lo <= self.dep[t] < hi]
            self.blocks[b] = keep
            self.starts[b], self.slots[b] = out
        return removed + self._remove(broken)


def _end_need_j(instance: Instance, ta: TripArrays, start_lb_j: np.ndarray) -> np.ndarray:
    """Least energy a bus should end a block with after each trip [J]: 0 at a charger (it
    charges there) or where no trip departs later (it pulls in), else the least start energy
    of the trips departing there later (it can drive on)."""
    dh = instance.deadheads
    chargers = {dh.idx(c.location) for c in instance.chargers}
    need = np.zeros(ta.energy_j.size)
    ready = ta.arrival_s + instance.min_turnaround_s
    for loc in set(ta.destination.tolist()) - chargers:
        dep = np.flatnonzero(ta.origin == loc)
        if dep.size == 0:
            continue
        dep = dep[np.argsort(ta.departure_s[dep], kind="stable")]
        suffix = np.minimum.accumulate(start_lb_j[dep][::-1])[::-1]
        ends = np.flatnonzero(ta.destination == loc)
        at = np.searchsorted(ta.departure_s[dep], ready[ends])
        need[ends] = np.where(at < dep.size, suffix[np.minimum(at, dep.size - 1)], 0.0)
    return need


def _score(blocks: list[list[int]]) -> tuple[int, int]:
    """Lexicographic: fewer blocks first, then more concentrated trips (sum of squares)."""
    return len(blocks), -sum(len(b) ** 2 for b in blocks)


def solve_lns(instance: Instance, config: StaticPlanConfig = StaticPlanConfig()) -> Plan:
    """Plan a day by charge-aware insertion and large-neighbourhood search (module docstring).

    Parameters
    ----------
    instance : the day.
    config : planning model (safety margin, buffers, minimum charge) and the search's budget
        (``lns_iterations``, ``lns_time_limit_s`` [s], ``lns_destroy_blocks``, ``lns_seed``).

    Returns
    -------
    Plan with method "lns" (or the best-fit heuristic's where that has fewer buses) and
    status "feasible"; ``solve_time_s`` is the wall time of the search [s].
    """
    t0 = time.perf_counter()
    search = _Search(instance, config)
    for j in np.lexsort((np.arange(search.dep.size), search.dep)):
        search.insert(int(j))
    rng = np.random.default_rng(config.lns_seed)
    best = search.snapshot()
    best_score = current = _score(search.blocks)
    bound = fleet_lower_bound(instance, search.energy, search.ta, config.min_charge_s)
    lower = bound.value
    for _ in range(config.lns_iterations):
        if best_score[0] <= lower or time.perf_counter() - t0 > config.lns_time_limit_s:
            break
        snap = search.snapshot()
        if rng.random() < 0.5:
            removed = search.destroy_window(rng)
        else:
            removed = search.destroy(rng, int(rng.integers(1, config.lns_destroy_blocks + 1)))
        for t in sorted(removed, key=lambda t: (search.dep[t], t)):
            search.insert(t, rng)
        score = _score(search.blocks)
        if score < current or (score[0] == current[0] and rng.random() < _PLATEAU_WALK):
            current = score
            if score < best_score:
                best, best_score = search.snapshot(), score
        else:
            search.restore(snap)
    search.restore(best)
    heuristic = solve_heuristic(instance, config)
    if heuristic.fleet_size < len(search.blocks):  # the best-fit plan is the floor of this one
        return dataclasses.replace(heuristic, lower_bound=bound)  # with the chain bound found here
    return _plan(search, time.perf_counter() - t0, bound)


def _plan(search: _Search, seconds: float, bound: FleetLowerBound) -> Plan:
    inst, cfg = search.inst, search.cfg
    trips = inst.timetable.trips
    order = sorted(range(len(search.blocks)), key=lambda b: search.dep[search.blocks[b][0]])
    blocks, slots = [], []
    for new_id, b in enumerate(order):  # the slots were taken against all others': consistent
        blocks.append(Block(new_id, tuple(trips[t].trip_id for t in search.blocks[b]),
                            tuple(search.starts[b])))
        slots += [ChargingSlot(new_id, inst.chargers[ch].charger_id, trips[before].trip_id, s, e, added)
                  for ch, s, e, added, before in search.slots[b]]
    fleet = len(blocks)
    return Plan(tuple(blocks), tuple(slots), "lns", "feasible", seconds,
                bound, cfg.safety_margin,
                float(fleet * cfg.fleet_weight_eur), cfg.arrival_buffer_soc, cfg.parked_power_w)
