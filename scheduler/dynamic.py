"""Dynamic dispatcher: rolling-horizon re-planning from on-line trip-energy predictions.

Every ``replan_interval_s`` (and at once after any bus changes state, or a vetoed departure) it:

1. learns, per line, the ratio actual/planned trip energy (EMA over completed trips) and the
   ratio of the ECP's current on-line predictions E_trip (their P90 with ``plan_on = "p90"``)
   to the planned energy of trips under way; the larger of the two (conservative) scales the planned energy of upcoming trips of that
   line, times ``energy_margin`` (``margin_rule = "fixed"``) or plus ``spread_z`` exponentially
   weighted standard deviations of the line's completed ratios (``"spread"``: a margin as wide as
   the line's trips scatter, the fixed one until the line has two); durations are scaled the same
   way from predicted arrivals;
2. predicts each bus's availability: idle/charging -> now, where it stands, soc*C; on a trip ->
   ECP predicted arrival at the destination with soc*C - (E_trip - energy used so far), the ECP's
   terminal energies scaled to SOC units by :attr:`DynamicDispatcher.soc_per_terminal`; deadheading
   -> its ETA at the deadhead destination (``on_trip_predictions`` keeps only one of the two
   on-trip predictions, the other taken as without predictions);
3. assigns buses to the trips departing within ``horizon_s`` with :func:`scheduler.replan.replan`
   (staged linear_sum_assignment; lateness, deadhead, spare use and block swaps cost; reserve or
   arrival-SOC violations are infeasible; charging while waiting has value; with
   ``weights.strand > 0`` a pair costs its probability of stranding times that weight, the trip's
   energy taken as normal with the estimate as mean and :meth:`DynamicDispatcher.energy_sd`).
   Only the resulting queues are kept: the next re-plan revises them (receding horizon);
4. cancels trips that are due and that no bus can take; sends idle buses without work and below
   soc_max to the nearest charger; buses charge opportunistically whenever idle at a charger.

At departure the bus is checked again against the latest prediction and vetoed if
``soc*C - E_hat < (soc_min + buffer)*C`` or ``soc < reserve``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from scheduler.dispatch_base import BaseDispatcher
from scheduler.model import Instance, Trip
from scheduler.plan import Plan
from scheduler.protocol import (BusObservation, BusState, CallSpare, CancelTrip, Command, Deadhead, StartTrip,
                                StopCharging)
from scheduler.replan import FleetState, ReplanWeights, UpcomingTrips, replan


@dataclass(frozen=True)
class DynamicConfig:
    horizon_s: float = 5400.0
    replan_interval_s: float = 60.0
    stage_window_s: float = 900.0
    energy_margin: float = 1.05
    buffer_soc: float = 0.02
    max_late_s: float = 900.0
    max_delay_s: float = 1800.0
    min_charge_s: float = 300.0
    ema_alpha: float = 0.3
    plan_on: str = "point"  #: "p90": plan buses on trips with the upper bound of the prediction
    #: False: plan on the observed SOC and the per-line ratios of completed trips only (no on-trip
    #: energy or arrival predictions), to measure what the predictions add
    use_predictions: bool = True
    #: with ``use_predictions``: which on-trip predictions the re-plan takes, to tell their effects
    #: apart: "energy_and_arrival" (both), "energy" (arrivals from the planned running time times
    #: the line's learned ratio, as without predictions) or "arrival" (a bus's energy at arrival
    #: from its trip's estimate, as without predictions)
    on_trip_predictions: str = "energy_and_arrival"
    #: where a bus on a trip has no arrival prediction taken: it arrives after this times its
    #: remaining planned running time (the planned time times the line's learned ratio, less the
    #: time driven). 1: as planned; below 1 an optimistic rule without any ECP, to ask whether the
    #: paper mode's early arrivals (about half the running time) need an ECP at all (round 20)
    arrival_remaining_factor: float = 1.0
    #: "fixed": a line's estimate is its ratio times ``energy_margin``; "spread": its ratio plus
    #: ``spread_z`` standard deviations of its completed trips' ratios (module docstring, step 1)
    margin_rule: str = "fixed"
    spread_z: float = 1.2816  #: one-sided 90 % of a normal distribution
    #: the learned actual/planned energy ratio a trip is planned on is at least this. 0 (default):
    #: the ratio alone. 1: no trip is planned on less than its planned energy, which on a history
    #: plan is the history's percentile (a ratio learned against a P95 sits below 1 on most days,
    #: so without a floor the estimate falls to about the mean times the margin)
    min_energy_ratio: float = 0.0
    #: coefficient of variation of a trip's energy for the re-plan's stranding risk (used with
    #: ``weights.strand > 0``): sigma = energy_cv x the estimate, or the line's learned spread
    #: when that is wider
    energy_cv: float = 0.1
    #: True: static's hold rule for the dispatcher too: the re-plan may give a trip to a bus that
    #: stands at a charger short of energy, departing late by the time it takes to charge the
    #: deficit (:func:`scheduler.replan.replan`), and a bus that fails the check at departure
    #: charges where it stands until it passes (or the trip is ``max_delay_s`` late) instead of
    #: handing the trip back to the re-plan, which then cancels it when no other bus passes
    hold_to_charge: bool = False
    weights: ReplanWeights = ReplanWeights()

    def __post_init__(self) -> None:
        if self.on_trip_predictions not in ("energy_and_arrival", "energy", "arrival"):
            raise ValueError(f"DynamicConfig.on_trip_predictions: {self.on_trip_predictions!r} is not one of "
                             "'energy_and_arrival', 'energy', 'arrival'")
        if not 0.0 < self.arrival_remaining_factor <= 2.0:
            raise ValueError(f"DynamicConfig.arrival_remaining_factor: {self.arrival_remaining_factor} is not in (0, 2]")


class DynamicDispatcher(BaseDispatcher):
    mode = "dynamic"

    def __init__(self, instance: Instance, plan: Plan | None = None, config: DynamicConfig = DynamicConfig()):
        super().__init__(instance, config.min_charge_s, config.max_delay_s, opportunistic=True)
        self.cfg = config
        tt = instance.timetable
        dh = instance.deadheads
        self.bus_ids = list(instance.fleet.all_ids)
        self.bus_index = {b: k for k, b in enumerate(self.bus_ids)}
        self.planned_e = tt.column("planned_energy_j").astype(float)
        self.planned_dur = tt.column("arrival_s") - tt.column("departure_s")
        self.dep = tt.column("departure_s").astype(float)
        self.orig = np.array([dh.idx(t.origin) for t in tt.trips])
        self.dest = np.array([dh.idx(t.destination) for t in tt.trips])
        self.line = [t.line_id for t in tt.trips]
        self.incumbent_plan = np.full(len(tt), -1)
        if plan is not None:
            for k, block in enumerate(plan.blocks[:len(self.bus_ids)]):
                for tid in block.trip_ids:
                    self.incumbent_plan[tt.index[tid]] = k
        rate = np.zeros(len(dh.locations))
        for c in instance.chargers:
            rate[dh.idx(c.location)] = c.power_w * c.efficiency
        self.rate_at = rate
        self._released: tuple[float, set[str]] = (math.nan, set())   # (step, buses told to unplug for a hold)
        self.cap_soc = min([instance.fleet.battery.soc_max] + [c.cv_threshold_soc for c in instance.chargers])
        self.ema_e: dict[str, float] = {}
        self.ema_d: dict[str, float] = {}
        self.var_e: dict[str, float] = {}  # exponentially weighted variance of ema_e's ratios
        self.n_done: dict[str, int] = {}
        self.seen_last: set[str] = set()
        # what the SOC fell by, and the terminal energy, over the completed trips (soc_per_terminal)
        self.soc_drop_sum_j = 0.0
        self.terminal_sum_j = 0.0
        self.trip_start: dict[str, float] = {}
        self.dh_eta: dict[str, tuple[float, float, str]] = {}
        self.dh_eta_from: dict[str, str] = {}
        self.last_replan = -np.inf
        self.force = False
        self.prev_state: dict[str, BusState] = {}
        self.unassigned: set[int] = set()

    # -- learning from observations ----------------------------------------------------------
    def observe(self, now_s: float, observations) -> None:
        super().observe(now_s, observations)
        a = self.cfg.ema_alpha
        for o in observations:
            if self.prev_state.get(o.bus_id) not in (None, o.state):
                self.force = True
            self.prev_state[o.bus_id] = o.state
            if o.state == BusState.ON_TRIP and o.trip_id not in self.trip_start:
                self.trip_start[o.trip_id] = now_s
            if o.last_trip_id and o.last_trip_id not in self.seen_last and o.last_trip_energy_j is not None:
                self.seen_last.add(o.last_trip_id)
                k = self.instance.timetable.index[o.last_trip_id]
                line = self.line[k]
                self._learn_energy_ratio(line, o.last_trip_energy_j / max(self.planned_e[k], 1.0))
                if o.last_trip_terminal_energy_j is not None and o.last_trip_terminal_energy_j > 0.0:
                    self.soc_drop_sum_j += o.last_trip_energy_j
                    self.terminal_sum_j += o.last_trip_terminal_energy_j
                if o.last_trip_arrival_s is not None and o.last_trip_id in self.trip_start:
                    rd = (o.last_trip_arrival_s - self.trip_start[o.last_trip_id]) / self.planned_dur[k]
                    self.ema_d[line] = rd if line not in self.ema_d else (1 - a) * self.ema_d[line] + a * rd

    def _learn_energy_ratio(self, line: str, r: float) -> None:
        """Fold one completed trip's actual/planned energy ratio into the line's EMA and its
        exponentially weighted variance (West 1979's incremental form, weight ``ema_alpha``)."""
        a = self.cfg.ema_alpha
        self.n_done[line] = self.n_done.get(line, 0) + 1
        if line not in self.ema_e:
            self.ema_e[line], self.var_e[line] = r, 0.0
            return
        diff = r - self.ema_e[line]
        self.ema_e[line] = (1 - a) * self.ema_e[line] + a * r  # as before the variance was kept: same bits
        self.var_e[line] = (1 - a) * (self.var_e[line] + a * diff * diff)

    def _ratios(self) -> tuple[dict[str, float], dict[str, float]]:
        cur_e: dict[str, list[float]] = {}
        cur_d: dict[str, list[float]] = {}
        # with both predictions on, a trip's arrival counts once it has an energy prediction too
        arrival_only = self._uses("arrival") and not self._uses("energy")
        for o in self.obs.values():
            e = self.predicted_energy(o) if o.state == BusState.ON_TRIP else None
            if o.state == BusState.ON_TRIP and (e is not None or arrival_only):
                k = self.instance.timetable.index[o.trip_id]
                if e is not None:
                    cur_e.setdefault(self.line[k], []).append(e / max(self.planned_e[k], 1.0))
                if self._uses("arrival") and o.predicted_arrival_s is not None and o.trip_id in self.trip_start:
                    cur_d.setdefault(self.line[k], []).append(
                        (o.predicted_arrival_s - self.trip_start[o.trip_id]) / self.planned_dur[k])
        out = []
        for ema, cur in ((self.ema_e, cur_e), (self.ema_d, cur_d)):
            r = {}
            for line in set(ema) | set(cur):
                vals = [ema[line]] if line in ema else []
                if line in cur:
                    vals.append(float(np.mean(cur[line])))
                r[line] = max(max(vals), 1.0) if ema is self.ema_d else max(vals)
            out.append(r)
        return out[0], out[1]

    @property
    def soc_per_terminal(self) -> float:
        """SOC drop x capacity per joule at the pack's terminals over the completed trips (1 before
        the first): the on-line ECP predicts terminal energy (U x I) while the dispatcher budgets
        SOC x capacity, and in SUMO the SOC falls 4-5 % more (:mod:`scheduler.history`)."""
        return self.soc_drop_sum_j / self.terminal_sum_j if self.terminal_sum_j > 0.0 else 1.0

    def _uses(self, what: str) -> bool:
        """Whether the re-plan takes the on-trip prediction ``what`` ("energy" or "arrival")."""
        return self.cfg.use_predictions and self.cfg.on_trip_predictions in (what, "energy_and_arrival")

    def predicted_energy(self, o: BusObservation) -> float | None:
        """The on-trip prediction planned on, in SOC units (the ECP's value times
        :attr:`soc_per_terminal`): the P90 with ``plan_on = "p90"`` when there is one; None
        without predictions (or with the arrival predictions only)."""
        if not self._uses("energy"):
            return None
        p = o.predicted_trip_energy_j
        if self.cfg.plan_on == "p90" and o.predicted_trip_energy_p90_j is not None:
            p = o.predicted_trip_energy_p90_j
        return None if p is None else p * self.soc_per_terminal

    def predicted_arrival(self, o: BusObservation, k: int, start_s: float, ratio_d: dict[str, float],
                          now_s: float) -> float:
        """Arrival of a bus on trip ``k``: the on-line prediction, else (no predictions, the energy
        predictions only, or none yet) its start plus the planned running time times the line's
        learned duration ratio, the part still ahead scaled by ``arrival_remaining_factor``."""
        if self._uses("arrival") and o.predicted_arrival_s is not None:
            return o.predicted_arrival_s
        glob = max(ratio_d.values()) if ratio_d else 1.0
        planned_s = start_s + self.planned_dur[k] * ratio_d.get(self.line[k], glob)
        f = self.cfg.arrival_remaining_factor
        return planned_s if f == 1.0 else now_s + f * max(planned_s - now_s, 0.0)  # 1: the same bits

    def energy_estimate(self, k: int, ratio_e: dict[str, float]) -> float:
        """The battery energy trip ``k`` is planned on [J]: the planned energy times the line's
        ratio (the largest line's before the line has one, at least ``min_energy_ratio``) and the
        margin of ``margin_rule``."""
        glob = max(ratio_e.values()) if ratio_e else 1.0
        line = self.line[k]
        ratio = max(ratio_e.get(line, glob), self.cfg.min_energy_ratio)
        if self.cfg.margin_rule == "spread" and self.n_done.get(line, 0) >= 2:
            return float(self.planned_e[k] * (ratio + self.cfg.spread_z * np.sqrt(self.var_e[line])))
        return float(self.planned_e[k] * ratio * self.cfg.energy_margin)

    def energy_sd(self, k: int, estimate_j: float) -> float:
        """Standard deviation of trip ``k``'s battery energy [J] for the stranding risk:
        ``energy_cv`` times the estimate, or the line's learned spread (ratios' exponentially
        weighted standard deviation times the planned energy, after two completed trips) when
        that is wider: a line's first trips say little about its scatter."""
        sd = self.cfg.energy_cv * estimate_j
        line = self.line[k]
        if self.n_done.get(line, 0) >= 2:
            sd = max(sd, float(self.planned_e[k] * np.sqrt(self.var_e[line])))
        return sd

    # -- re-planning ---------------------------------------------------------------------------
    def fleet_state(self, now_s: float, ratio_e: dict[str, float],
                    ratio_d: dict[str, float] | None = None) -> FleetState:
        dh = self.instance.deadheads
        C = self.instance.fleet.battery.capacity_j
        n = len(self.bus_ids)
        ready = np.full(n, now_s)
        loc = np.zeros(n, dtype=int)
        energy = np.zeros(n)
        avail = np.zeros(n, dtype=bool)
        for b, k in self.bus_index.items():
            o = self.obs.get(b)
            if o is None or o.state == BusState.STRANDED:
                continue
            avail[k] = True
            energy[k] = o.soc * C
            if o.state in (BusState.IDLE, BusState.CHARGING):
                loc[k] = dh.idx(o.location)
                ready[k] = max(now_s, self.ready_s(o))  # the turnaround after its last trip
            elif o.state == BusState.ON_TRIP:
                t = self.instance.timetable.index[o.trip_id]
                loc[k] = self.dest[t]
                pred = self.predicted_energy(o)
                pred = pred if pred is not None else self.energy_estimate(t, ratio_e)
                # energy_used_j is terminal energy, like the ECP's prediction: both in SOC units here
                energy[k] -= max(pred - (o.energy_used_j or 0.0) * self.soc_per_terminal, 0.0)
                start = self.trip_start.get(o.trip_id, now_s)
                arr = self.predicted_arrival(o, t, start, ratio_d or {}, now_s)
                ready[k] = max(arr, now_s) + self.instance.min_turnaround_s
            else:
                t0, t1, to = self.dh_eta.get(b, (now_s, now_s, o.destination or self.instance.fleet.depot))
                loc[k] = dh.idx(to)
                ready[k] = max(t1, now_s)
                frac = 1.0 if t1 <= t0 else np.clip((t1 - now_s) / (t1 - t0), 0.0, 1.0)
                src = self.dh_eta_from.get(b, to)
                energy[k] -= frac * dh.energy_j[dh.idx(src), dh.idx(to)]
        unused = np.array([b in self.spares and b not in self.activated for b in self.bus_ids])
        return FleetState(ready, loc, energy, self.rate_at[loc], unused, avail)

    def _prepare(self, now_s: float) -> None:
        if not (self.force or now_s - self.last_replan >= self.cfg.replan_interval_s):
            return
        t0 = time.perf_counter()
        self.force = False
        self.last_replan = now_s
        ratio_e, ratio_d = self._ratios()
        fs = self.fleet_state(now_s, ratio_e, ratio_d)
        pend = np.array([k for k, t in enumerate(self.instance.timetable.trips)
                         if self.status[t.trip_id] == "pending" and self.dep[k] <= now_s + self.cfg.horizon_s], dtype=int)
        current = {tid: self.bus_index[b] for b, q in self.queue.items() for tid in q[:1]}
        tt = self.instance.timetable
        inc = np.array([current.get(tt.trips[k].trip_id, self.incumbent_plan[k]) for k in pend], dtype=int)
        glob_d = max(ratio_d.values()) if ratio_d else 1.0
        est = np.array([self.energy_estimate(k, ratio_e) for k in pend])
        sd = np.array([self.energy_sd(k, e) for k, e in zip(pend, est)]) if self.cfg.weights.strand > 0 else None
        up = UpcomingTrips(self.dep[pend], self.orig[pend], self.dest[pend], est,
                           np.array([self.planned_dur[k] * ratio_d.get(self.line[k], glob_d) for k in pend]), inc,
                           sd)
        b = self.instance.fleet.battery
        dh = self.instance.deadheads
        assign = replan(fs, up, dh.time_s, dh.energy_j, b.capacity_j, b.soc_min, b.reserve_soc, self.cap_soc,
                        self.cfg.buffer_soc, self.cfg.max_late_s, self.cfg.stage_window_s, self.cfg.weights,
                        self.instance.min_turnaround_s, self.cfg.hold_to_charge)
        self.queue = {bus: [] for bus in self.bus_ids}
        for pos in np.argsort(up.departure_s, kind="stable"):
            if assign[pos] >= 0:
                self.queue[self.bus_ids[assign[pos]]].append(tt.trips[pend[pos]].trip_id)
        self.unassigned = {int(pend[p]) for p in np.nonzero(assign < 0)[0]}
        for bus in self.bus_ids:
            o = self.obs.get(bus)
            if self.queue[bus]:
                self.charge_request.pop(bus, None)
            elif (o is not None and o.state == BusState.IDLE and o.soc < b.soc_max - 0.05
                  and not (bus in self.spares and bus not in self.activated)):
                cid = self.nearest_charger(o.location)
                if cid is not None:
                    self.charge_request[bus] = (cid, b.soc_max)
        self.latency_s.append(time.perf_counter() - t0)

    def _extra_commands(self, now_s: float) -> list[Command]:
        cmds: list[Command] = []
        for k in sorted(self.unassigned):
            tid = self.instance.timetable.trips[k].trip_id
            if self.dep[k] <= now_s and self.status[tid] == "pending":
                cmds.append(CancelTrip(tid, "no feasible bus in the re-plan"))
                self.unassigned.discard(k)
        return cmds

    def _start(self, bus: str, trip: Trip, o: BusObservation, now_s: float) -> StartTrip:
        ratio_e, ratio_d = self._ratios()
        k = self.instance.timetable.index[trip.trip_id]
        glob = max(ratio_d.values()) if ratio_d else 1.0
        return StartTrip(bus, trip.trip_id, "re-plan assignment; energy check passed",
                         self.energy_estimate(k, ratio_e),
                         now_s + self.planned_dur[k] * ratio_d.get(self.line[k], glob))

    def _before_start(self, bus: str, trip: Trip, o: BusObservation, now_s: float) -> list[Command] | None:
        b = self.instance.fleet.battery
        ratio_e, _ = self._ratios()
        est = self.energy_estimate(self.instance.timetable.index[trip.trip_id], ratio_e)
        if o.soc >= b.reserve_soc and o.soc * b.capacity_j - est >= (b.soc_min + self.cfg.buffer_soc) * b.capacity_j:
            return None
        c = self.instance.charger_at(o.location) if self.cfg.hold_to_charge else None
        if c is not None:
            return self._hold(bus, trip, o, c.charger_id)
        self.queue[bus] = []
        self.force = True
        return []

    def _hold(self, bus: str, trip: Trip, o: BusObservation, charger_id: str) -> list[Command]:
        """Charge a bus that failed the check at departure where it stands until it passes. A bus
        charging there on a request without work gives its plug up (a held trip comes first);
        with no plug to be had, the re-plan looks for another bus."""
        why = f"hold {trip.trip_id}: charging until the energy check passes"
        smax = self.instance.fleet.battery.soc_max
        cmds = self._start_charging(bus, o, charger_id, smax, why)
        if cmds or o.state == BusState.CHARGING:
            return cmds
        # the observations are the step's start: a bus already told to give its plug up in this
        # step still shows as charging, and must not be stopped again for a second held trip
        released = self._released[1] if self._released[0] == self.now_s else set()
        idle = [x for b, x in self.obs.items() if b != bus and x.state == BusState.CHARGING
                and not x.auto_charging and x.charger_id == charger_id and not self.queue.get(b)
                and b not in released]
        if idle:
            other = max(idle, key=lambda x: (x.soc, x.bus_id))
            self._released = (self.now_s, released | {other.bus_id})
            self._plugs_used[charger_id] -= 1
            return [StopCharging(other.bus_id, f"plug to {bus}, held for {trip.trip_id}")] + \
                self._start_charging(bus, o, charger_id, smax, why)
        self.force = True
        return []

    def control(self, now_s: float) -> list[Command]:
        cmds = super().control(now_s)
        for c in cmds:
            if isinstance(c, (Deadhead, CallSpare)):
                frm = self.obs[c.bus_id].location
                self.dh_eta[c.bus_id] = (now_s, now_s + self.dh_time(frm, c.to_location), c.to_location)
                self.dh_eta_from[c.bus_id] = frm
        return cmds
