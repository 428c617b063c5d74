"""Shared execution layer of the dispatchers: turn per-bus trip queues into protocol commands.

Each bus has a queue of trip ids and optional planned charging stops (``charge_before``) and
stand-alone charging requests. At every control step, for every bus that stands still (lowest SOC
first, so scarce plugs go to the emptiest buses):

1. a charging request is served first (deadhead to the charger, charge to its target);
2. a planned charging stop before the next trip is made if there is still time to reach the
   charger, charge ``min_charge_s`` and reach the trip origin;
3. the bus leaves for the trip origin when ``now >= departure - deadhead_time - step`` and starts
   the trip at ``now >= max(departure, last arrival + min_turnaround)`` (a late bus starts as soon
   as its turnaround is over: delays propagate);
4. a trip more than ``max_delay_s`` late when its bus is ready is cancelled;
5. subclasses veto a departure in ``_before_start`` (static: reserve check; dynamic: prediction check);
6. pull-in: once no trip of the day is pending, a bus with nothing queued that stands away from
   the depot returns to it, before any charging request (the same end of day for every policy;
   a no-op where the depot is the terminal).
"""

from __future__ import annotations

import math
from typing import Sequence

from scheduler.protocol import (BusObservation, BusState, CallSpare, CancelTrip, Command, Deadhead, Decision,
                                DispatchLog, StartCharging, StartTrip, StopCharging)
from scheduler.model import Instance, Trip


class BaseDispatcher:
    mode = "base"

    def __init__(self, instance: Instance, min_charge_s: float = 300.0, max_delay_s: float = 1800.0,
                 opportunistic: bool = False) -> None:
        self.instance = instance
        self.min_charge_s = min_charge_s
        self.max_delay_s = max_delay_s
        self.opportunistic = opportunistic
        self.obs: dict[str, BusObservation] = {}
        self.now_s = -math.inf
        self.step_s = 0.0
        ids = instance.fleet.all_ids
        self.queue: dict[str, list[str]] = {b: [] for b in ids}
        self.charge_before: dict[tuple[str, str], str] = {}
        self.charge_done: set[tuple[str, str]] = set()
        self.charge_request: dict[str, tuple[str, float]] = {}
        self.status: dict[str, str] = {t.trip_id: "pending" for t in instance.timetable.trips}
        self.spares = set(instance.fleet.spare_ids)
        self.activated: set[str] = set()
        self.decisions: list[Decision] = []
        self.latency_s: list[float] = []
        self._plugs_used: dict[str, int] = {}
        self._any_pending = True

    # -- protocol --------------------------------------------------------------------------
    def observe(self, now_s: float, observations: Sequence[BusObservation]) -> None:
        if now_s > self.now_s and math.isfinite(self.now_s):
            self.step_s = now_s - self.now_s
        self.now_s = now_s
        for o in observations:
            self.obs[o.bus_id] = o
            if o.trip_id is not None and self.status.get(o.trip_id) == "pending":
                self.status[o.trip_id] = "started"

    def control(self, now_s: float) -> list[Command]:
        self._prepare(now_s)
        self._plugs_used = {}
        for o in self.obs.values():
            # a plug held by the shared charge-when-waiting rule is free for a dispatcher's charging
            if o.state == BusState.CHARGING and o.charger_id and not o.auto_charging:
                self._plugs_used[o.charger_id] = self._plugs_used.get(o.charger_id, 0) + 1
        cmds: list[Command] = list(self._extra_commands(now_s))
        self._any_pending = "pending" in self.status.values()
        for bus in sorted(self.obs, key=lambda b: (self.obs[b].soc, b)):
            cmds += self._drive(bus, now_s)
        for c in cmds:
            self.decisions.append(Decision(now_s, c))
            if isinstance(c, CancelTrip):
                self.status[c.trip_id] = "cancelled"
            elif isinstance(c, StartTrip):
                self.status[c.trip_id] = "started"
            elif isinstance(c, CallSpare):
                self.activated.add(c.bus_id)
        return cmds

    def record(self) -> DispatchLog:
        return DispatchLog(self.mode, tuple(self.decisions), tuple(self.latency_s))

    # -- hooks -----------------------------------------------------------------------------
    def _prepare(self, now_s: float) -> None:
        pass

    def _extra_commands(self, now_s: float) -> list[Command]:
        return []

    def _before_start(self, bus: str, trip: Trip, o: BusObservation, now_s: float) -> list[Command] | None:
        return None

    def _start(self, bus: str, trip: Trip, o: BusObservation, now_s: float) -> StartTrip:
        """The StartTrip command with the reason and the energy/arrival the departure was planned on."""
        return StartTrip(bus, trip.trip_id, "planned", trip.planned_energy_j, now_s + trip.duration_s)

    def ready_s(self, o: BusObservation) -> float:
        """Earliest departure of a bus by the turnaround rule [s]."""
        last = o.last_trip_arrival_s
        return -math.inf if last is None else last + self.instance.min_turnaround_s

    # -- helpers ---------------------------------------------------------------------------
    def dh_time(self, a: str, b: str) -> float:
        dh = self.instance.deadheads
        return float(dh.time_s[dh.idx(a), dh.idx(b)])

    def nearest_charger(self, location: str) -> str | None:
        best = None
        for c in self.instance.chargers:
            t = self.dh_time(location, c.location)
            if best is None or t < best[0]:
                best = (t, c.charger_id)
        return None if best is None else best[1]

    def next_trip(self, bus: str) -> Trip | None:
        q = self.queue[bus]
        while q and self.status[q[0]] != "pending":
            q.pop(0)
        return self.instance.timetable.trip(q[0]) if q else None

    def _move(self, bus: str, to: str) -> Command:
        if bus in self.spares and bus not in self.activated:
            return CallSpare(bus, to)
        return Deadhead(bus, to)

    def _plug_free(self, charger_id: str) -> bool:
        c = self.instance.charger(charger_id)
        return self._plugs_used.get(charger_id, 0) < c.points

    def _start_charging(self, bus: str, o: BusObservation, charger_id: str, target: float,
                        reason: str = "") -> list[Command]:
        if o.soc >= target - 1e-3:
            return []
        if o.state == BusState.CHARGING:
            if not (o.auto_charging and o.charger_id == charger_id):
                return []
        elif not self._plug_free(charger_id):
            return []
        # a bus charging by the waiting rule claims its plug (the ledger no longer gives it away)
        self._plugs_used[charger_id] = self._plugs_used.get(charger_id, 0) + 1
        return [StartCharging(bus, charger_id, float(target), reason)]

    def _stop(self, o: BusObservation) -> list[Command]:
        return [StopCharging(o.bus_id)] if o.state == BusState.CHARGING else []

    def _on_stranded(self, bus: str, now: float) -> list[Command]:
        """A stranded bus's queued trips are cancelled when they fall due (subclasses may hand them over)."""
        q = self.queue[bus]
        cmds = []
        while q and (self.status[q[0]] != "pending" or self.instance.timetable.trip(q[0]).departure_s <= now):
            tid = q.pop(0)
            if self.status[tid] == "pending":
                cmds.append(CancelTrip(tid, f"{bus} stranded"))
        return cmds

    def _drive(self, bus: str, now: float) -> list[Command]:
        o = self.obs[bus]
        if o.state == BusState.STRANDED:
            return self._on_stranded(bus, now)
        if o.state not in (BusState.IDLE, BusState.CHARGING):
            return []
        loc = o.location
        smax = self.instance.fleet.battery.soc_max
        depot = self.instance.fleet.depot
        if not self._any_pending and self.next_trip(bus) is None:
            # service is over: back to the depot, and no more charging away from it
            req = self.charge_request.get(bus)
            if req is not None and self.instance.charger(req[0]).location != depot:
                del self.charge_request[bus]
            if loc != depot:
                return self._pull_in(bus, o)
        req = self.charge_request.get(bus)
        if req is not None:
            cid, target = req
            cloc = self.instance.charger(cid).location
            if o.soc >= target - 1e-3:
                del self.charge_request[bus]
            elif loc != cloc:
                return self._stop(o) + [self._move(bus, cloc)]
            else:
                return self._start_charging(bus, o, cid, target, "charging request")
        trip = self.next_trip(bus)
        if trip is None:
            return self._pull_in(bus, o)
        if now > trip.departure_s + self.max_delay_s:
            self.queue[bus].pop(0)
            return [CancelTrip(trip.trip_id, f"{bus} more than {self.max_delay_s:.0f} s late")]
        key = (bus, trip.trip_id)
        cid = self.charge_before.get(key)
        if cid is not None and key not in self.charge_done:
            cloc = self.instance.charger(cid).location
            if loc != cloc:
                # any charging time left is worth the detour: the plan already paid its deadhead energy
                if now + self.dh_time(loc, cloc) + self.dh_time(cloc, trip.origin) + self.step_s < trip.departure_s:
                    return self._stop(o) + [self._move(bus, cloc)]
                self.charge_done.add(key)
            elif now < trip.departure_s - self.dh_time(cloc, trip.origin) - self.step_s and o.soc < smax - 1e-3:
                return self._start_charging(bus, o, cid, smax, f"planned charge before {trip.trip_id}")
            else:
                self.charge_done.add(key)
        if loc == trip.origin:
            due = max(trip.departure_s, self.ready_s(o))
            if now >= due:
                veto = self._before_start(bus, trip, o, now)
                if veto is not None:
                    return veto
                return self._stop(o) + [self._start(bus, trip, o, now)]
            return self._opportunity(bus, o, due - now)
        leave_at = trip.departure_s - self.dh_time(loc, trip.origin)
        if now >= leave_at - self.step_s:
            return self._stop(o) + [self._move(bus, trip.origin)]
        return self._opportunity(bus, o, leave_at - now)

    def _pull_in(self, bus: str, o: BusObservation) -> list[Command]:
        depot = self.instance.fleet.depot
        if o.location == depot or o.location is None or self._any_pending:
            return []
        return self._stop(o) + [Deadhead(bus, depot, "pull-in")]

    def _opportunity(self, bus: str, o: BusObservation, slack_s: float) -> list[Command]:
        if not self.opportunistic or slack_s < self.min_charge_s:
            return []
        c = self.instance.charger_at(o.location)
        if c is None:
            return []
        return self._start_charging(bus, o, c.charger_id, self.instance.fleet.battery.soc_max,
                                    "opportunity charge while waiting")

