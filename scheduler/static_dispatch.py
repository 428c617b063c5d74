"""Executing a static plan (the operators' baseline) through the dispatch protocol.

Policy, as in practice without on-line predictions:

* block k goes to regular bus k; blocks beyond the regular fleet go to spares, any further blocks'
  trips are cancelled when due;
* charging happens only in the planned slots (to soc_max, until the bus must leave);
* a late bus delays its next trip (it starts as soon as it reaches the origin; more than
  ``max_delay_s`` late -> cancelled);
* a stranded bus hands the rest of its block to the nearest idle spare, else its trips are cancelled;
* a bus standing at the origin at departure time with ``soc < reserve_soc`` does not start: it goes
  to the nearest charger and charges to soc_max, after which it joins the spare pool; the rest of its
  block is handed to the nearest idle spare (pool bus), which is called to the origin (the trip departs
  late); with no spare left the trip is cancelled and the bus resumes its block after charging to
  ``reserve + planned energy of its next trip + 5 %``.
"""

from __future__ import annotations

from scheduler.dispatch_base import BaseDispatcher
from scheduler.model import Instance, Trip
from scheduler.plan import Plan
from scheduler.protocol import BusObservation, BusState, CancelTrip, Command


class StaticDispatcher(BaseDispatcher):
    mode = "static"

    def __init__(self, plan: Plan, instance: Instance, min_charge_s: float = 300.0, max_delay_s: float = 1800.0):
        super().__init__(instance, min_charge_s, max_delay_s, opportunistic=False)
        self.plan = plan
        buses = list(instance.fleet.bus_ids) + list(instance.fleet.spare_ids)
        self.unserved: list[str] = []
        for k, block in enumerate(plan.blocks):
            if k < len(buses):
                self.queue[buses[k]] = list(block.trip_ids)
            else:
                self.unserved += list(block.trip_ids)
        owner = {b.block_id: buses[k] for k, b in enumerate(plan.blocks) if k < len(buses)}
        for s in plan.charging:
            if s.block_id in owner:
                self.charge_before[(owner[s.block_id], s.before_trip_id)] = s.charger_id
        self.pool = [s for s in instance.fleet.spare_ids if not self.queue[s]]
        self.recharging: set[str] = set()

    def _extra_commands(self, now_s: float) -> list[Command]:
        cmds: list[Command] = []
        for tid in list(self.unserved):
            if self.instance.timetable.trip(tid).departure_s <= now_s and self.status[tid] == "pending":
                cmds.append(CancelTrip(tid, "no bus for this block"))
                self.unserved.remove(tid)
        smax = self.instance.fleet.battery.soc_max
        for bus in list(self.recharging):
            if bus not in self.charge_request and self.obs[bus].soc >= smax - 0.02:
                self.recharging.discard(bus)
                self.pool.append(bus)
        return cmds

    def _before_start(self, bus: str, trip: Trip, o: BusObservation, now_s: float) -> list[Command] | None:
        b = self.instance.fleet.battery
        if o.soc >= b.reserve_soc:
            return None
        cid = self.nearest_charger(o.location)
        rest = list(self.queue[bus])
        self.queue[bus] = []
        spare = self._pick_spare(trip.origin)
        cmds: list[Command] = []
        if spare is not None:
            self.pool.remove(spare)
            self.queue[spare] = rest
            for t in rest:
                if (bus, t) in self.charge_before:
                    self.charge_before[(spare, t)] = self.charge_before.pop((bus, t))
            if cid is not None:
                self.charge_request[bus] = (cid, b.soc_max)
                self.recharging.add(bus)
            return []  # the spare's own drive step moves it to the origin
        cmds.append(CancelTrip(trip.trip_id, f"{bus} below reserve, no spare"))
        self.queue[bus] = rest[1:]
        if cid is not None:
            nxt = next((self.instance.timetable.trip(t) for t in rest[1:]), None)
            need = 0.0 if nxt is None else nxt.planned_energy_j / b.capacity_j
            self.charge_request[bus] = (cid, min(b.soc_max, b.reserve_soc + need + 0.05))
        return cmds

    def _on_stranded(self, bus: str, now_s: float) -> list[Command]:
        rest = [t for t in self.queue[bus] if self.status[t] == "pending"]
        if rest:
            spare = self._pick_spare(self.instance.timetable.trip(rest[0]).origin)
            if spare is not None:
                self.pool.remove(spare)
                self.queue[spare], self.queue[bus] = rest, []
                for t in rest:
                    if (bus, t) in self.charge_before:
                        self.charge_before[(spare, t)] = self.charge_before.pop((bus, t))
                return []
        return super()._on_stranded(bus, now_s)

    def _pick_spare(self, origin: str) -> str | None:
        idle = [s for s in self.pool if self.obs.get(s) is not None and self.obs[s].state == BusState.IDLE]
        if not idle:
            return None
        return min(idle, key=lambda s: (self.dh_time(self.obs[s].location, origin), s))
