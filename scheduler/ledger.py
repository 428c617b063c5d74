"""The fleet's book of record during a service day, shared by every executor.

An executor (the pure replay, or the SUMO co-simulation) owns the truth of how trips go; the
ledger owns the rules of the dispatch protocol (:mod:`scheduler.protocol`): which commands are
valid, bus states, plugs in use, what each trip and bus did, and the result tables. So the
replay and the co-simulation apply the same rules and produce the same columns.

The rules are the same for every dispatcher (:class:`LedgerRules`): a trip does not start below
the reserve SOC or less than the minimum turnaround after its bus arrived from its last trip;
plugs are never over-booked; and, as an option both sides get (on by default), every idle bus
standing at a charger is plugged in while it waits. A command that breaks a rule is refused with
a reason; every command, accepted or refused, is a row of the ``decisions`` table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import pandas as pd

from ebus.glossary import J_PER_KWH
from scheduler.metrics import end_state, summarize
from scheduler.model import Instance
from scheduler.protocol import (BusObservation, BusState, CallSpare, CancelTrip, Command, Deadhead,
                                StartCharging, StartTrip, StopCharging)


@dataclass
class LedgerBus:
    """One bus's state and running totals."""

    bus_id: str
    index: int
    is_spare: bool
    soc: float
    location: str | None
    state: BusState = BusState.IDLE
    trip: int = -1
    dest: str | None = None
    src: str | None = None
    charger: str | None = None
    target: float = 1.0
    charged_j: float = 0.0
    charge_start: float = 0.0
    charge_start_j: float = 0.0
    last: tuple | None = None
    cost_eur: float = 0.0
    deadhead_m: float = 0.0
    dh_m: float = 0.0
    driven_j: float = 0.0
    parked_j: float = 0.0       #: pack energy drawn while standing unplugged (idle or stranded) [J]
    aux_plugged_j: float = 0.0  #: auxiliaries the charger fed while the bus was plugged in [J]
    battery_loss_j: float = 0.0  #: the pack's internal (resistive) losses over the day [J]
    #: the pack's chemical energy at the start and end of the day (the plant's OCV curve) [J];
    #: NaN where a day has no plant (the replay)
    chemical_start_j: float = float("nan")
    chemical_end_j: float = float("nan")
    below_reserve_s: float = 0.0
    min_soc: float = 1.0
    trips_served: int = 0
    arrived_s: float = -np.inf  #: arrival of the bus's last trip [s]
    auto: bool = False          #: charging by the charge-when-waiting rule
    soc0: float = 0.0           #: SOC at the start of the day


@dataclass(frozen=True)
class LedgerRules:
    """The rules every dispatcher is held to (defaults: the instance's own values).

    min_turnaround_s: least time between a bus's arrival from a trip and its next departure [s];
    reserve_soc: least SOC to start a trip; charge_when_waiting: plug every idle bus standing at a
    charger in (target soc_max), lowest SOC first, whenever a plug is free.
    """

    min_turnaround_s: float
    reserve_soc: float
    charge_when_waiting: bool = True

    @classmethod
    def of(cls, instance: Instance, charge_when_waiting: bool = True) -> "LedgerRules":
        return cls(instance.min_turnaround_s, instance.fleet.battery.reserve_soc, charge_when_waiting)


@dataclass
class DayResult:
    """The tables of a day (units in column names) and what the ledger refused."""

    per_trip: pd.DataFrame
    per_bus: pd.DataFrame
    soc_series: pd.DataFrame
    charging: pd.DataFrame
    summary: dict
    rejected: list = field(default_factory=list)
    max_plugs_in_use: dict = field(default_factory=dict)
    decisions: pd.DataFrame = field(default_factory=pd.DataFrame)


# the states as module constants for the per-bus loops (an enum member looked up on its class
# costs 130 ns; observe and charge_waiting compare every bus's)
_IDLE, _ON_TRIP, _CHARGING, _DEADHEADING = (BusState.IDLE, BusState.ON_TRIP, BusState.CHARGING,
                                            BusState.DEADHEADING)

#: (predicted trip energy [J], predicted arrival [s], energy used so far [J]) of a bus on a trip
#: (bus, now) -> (predicted trip energy [J], its P90 [J] or None, predicted arrival [s],
#: energy used so far [J]) of a bus on a trip.
Prediction = Callable[[LedgerBus, float], tuple[float, Optional[float], float, float]]


#: columns of the decisions table (one row per command; energies [kWh], times [s after midnight])
DECISION_COLUMNS = ("time_s", "bus_id", "command", "trip_id", "target", "reason",
                    "predicted_energy_kwh", "predicted_arrival_s", "accepted", "refused_because")


def _nan(v) -> float:
    return np.nan if v is None else float(v)


class FleetLedger:
    """Bus states, trip status and records of one day under one dispatcher."""

    def __init__(self, instance: Instance, initial_soc=None, rules: LedgerRules | None = None) -> None:
        self.instance = instance
        self.rules = LedgerRules.of(instance) if rules is None else rules
        tt = instance.timetable
        b = instance.fleet.battery
        ids = instance.fleet.all_ids
        soc0 = np.broadcast_to(b.initial_soc if initial_soc is None else initial_soc, (len(ids),))
        self.buses = [LedgerBus(x, k, x.startswith("spare"), float(soc0[k]), instance.fleet.depot,
                                soc0=float(soc0[k])) for k, x in enumerate(ids)]
        self.by_id = {x.bus_id: x for x in self.buses}
        self.status = ["pending"] * len(tt)
        self.rec = [dict(bus_id=None, actual_departure_s=np.nan, actual_arrival_s=np.nan,
                         actual_energy_kwh=np.nan, predicted_energy_at_start_kwh=np.nan,
                         soc_at_departure=np.nan, soc_at_arrival=np.nan, cancel_reason="", err=[])
                    for _ in tt.trips]
        self.plugs = {c.charger_id: 0 for c in instance.chargers}
        self.max_plugs = dict(self.plugs)
        self.rejected: list = []
        self.soc_rows: list = []
        self.charge_rows: list = []
        self.decision_rows: list = []

    # ------------------------------------------------------------------ observe
    def observe(self, now: float, prediction: Prediction) -> list[BusObservation]:
        """One observation per bus; ``prediction`` gives the on-line values of buses on trips.

        Waiting buses are plugged in first when the rules charge while waiting."""
        if self.rules.charge_when_waiting:
            self.charge_waiting(now)
        out = []
        for x in self.buses:
            state = x.state
            # the SOC clipped to [0, 1] (min / max: np.clip costs 3 us a scalar, 226 buses a step)
            kw = dict(bus_id=x.bus_id, soc=float(min(max(x.soc, 0.0), 1.0)), state=state,
                      location=x.location, energy_charged_j=x.charged_j, charger_id=x.charger,
                      auto_charging=state == _CHARGING and x.auto)
            if x.last:
                kw.update(last_trip_id=x.last[0], last_trip_energy_j=x.last[1],
                          last_trip_arrival_s=x.last[2], last_trip_terminal_energy_j=x.last[3])
            if state == _ON_TRIP:
                energy, p90, arrival, used = prediction(x, now)
                kw.update(trip_id=self.instance.timetable.trips[x.trip].trip_id, destination=x.dest,
                          predicted_trip_energy_j=energy, predicted_trip_energy_p90_j=p90,
                          predicted_arrival_s=arrival,
                          energy_used_j=used)
            elif state == _DEADHEADING:
                kw.update(destination=x.dest)
            out.append(BusObservation(**kw))
        return out

    def prediction_error(self, x: LedgerBus, predicted_j: float, true_j: float) -> None:
        """Log |predicted - true| / true of a trip (its mean is the trip's mean error)."""
        if true_j > 0:
            self.rec[x.trip]["err"].append(abs(predicted_j - true_j) / true_j)

    # ------------------------------------------------------------------ control
    def charge_waiting(self, now: float) -> None:
        """Plug idle buses standing at a charger with a free plug in, lowest SOC first."""
        smax = self.instance.fleet.battery.soc_max
        waiting = [x for x in self.buses if x.state == _IDLE and x.soc < smax - 1e-3
                   and x.location is not None and self.instance.charger_at(x.location) is not None]
        for x in sorted(waiting, key=lambda x: (x.soc, x.index)):
            c = self.instance.charger_at(x.location)
            if self.plugs[c.charger_id] < c.points:
                self._plug(x, c, smax, now)
                x.auto = True

    def apply(self, cmd: Command, now: float) -> Optional[str]:
        """Apply one command by the rules; the reason when it is refused, else None."""
        why = self._apply(cmd, now)
        if why is not None:
            self.rejected.append((now, cmd, why))
        self._decide(cmd, now, why)
        return why

    def _decide(self, cmd: Command, now: float, why: Optional[str]) -> None:
        energy = getattr(cmd, "predicted_energy_j", None)
        self.decision_rows.append(dict(
            time_s=now, bus_id=getattr(cmd, "bus_id", None), command=type(cmd).__name__,
            trip_id=getattr(cmd, "trip_id", None),
            target=getattr(cmd, "to_location", None) or getattr(cmd, "charger_id", None),
            reason=getattr(cmd, "reason", ""),
            predicted_energy_kwh=np.nan if energy is None else energy / J_PER_KWH,
            predicted_arrival_s=_nan(getattr(cmd, "predicted_arrival_s", None)),
            accepted=why is None, refused_because=why or ""))

    def _plug(self, x: LedgerBus, c, target: float, now: float) -> None:
        self.plugs[c.charger_id] += 1
        self.max_plugs[c.charger_id] = max(self.max_plugs[c.charger_id], self.plugs[c.charger_id])
        x.state, x.charger, x.auto = BusState.CHARGING, c.charger_id, False
        x.target = min(target, self.instance.fleet.battery.soc_max)
        x.charge_start, x.charge_start_j = now, x.charged_j

    def _take_auto_plug(self, charger_id: str, now: float) -> bool:
        """Unplug the fullest bus charging by the waiting rule at a charger; False if none."""
        auto = [x for x in self.buses if x.state == BusState.CHARGING and x.auto and x.charger == charger_id]
        if not auto:
            return False
        self.end_charging(max(auto, key=lambda x: (x.soc, x.index)), now)
        return True

    def _start_trip_refusal(self, x: LedgerBus, now: float) -> Optional[str]:
        r = self.rules
        if x.soc < r.reserve_soc - 1e-9:
            return f"soc {x.soc:.3f} below the reserve {r.reserve_soc:.3f}"
        if now < x.arrived_s + r.min_turnaround_s - 1e-6:
            return (f"turnaround: arrived {now - x.arrived_s:.0f} s ago, "
                    f"minimum {r.min_turnaround_s:.0f} s")
        return None

    def _apply(self, cmd: Command, now: float) -> Optional[str]:
        tt = self.instance.timetable
        if isinstance(cmd, CancelTrip):
            k = tt.index.get(cmd.trip_id)
            if k is None or self.status[k] != "pending":
                return "trip not pending"
            self.status[k] = "cancelled"
            self.rec[k]["cancel_reason"] = cmd.reason
            return None
        x = self.by_id.get(cmd.bus_id)
        if x is None:
            return "unknown bus"
        if x.state not in (BusState.IDLE, BusState.CHARGING):
            return f"bus is {x.state.value}"
        if isinstance(cmd, StopCharging):
            if x.state == BusState.CHARGING:
                self.end_charging(x, now)
            return None
        if isinstance(cmd, StartCharging):
            c = next((c for c in self.instance.chargers if c.charger_id == cmd.charger_id), None)
            if c is None or c.location != x.location:
                return "bus not at that charger"
            if x.state == BusState.CHARGING and x.auto and x.charger == c.charger_id:
                x.auto = False  # the dispatcher takes the waiting charge over as its own
                x.target = min(cmd.target_soc, self.instance.fleet.battery.soc_max)
                return None
            if x.state == BusState.CHARGING:
                return "bus is already charging"
            if self.plugs[c.charger_id] >= c.points and not self._take_auto_plug(c.charger_id, now):
                return "no free plug"
            self._plug(x, c, cmd.target_soc, now)
            return None
        if isinstance(cmd, StartTrip):
            k = tt.index.get(cmd.trip_id)
            if k is None or self.status[k] != "pending":
                return "trip not pending"
            trip = tt.trips[k]
            if x.location != trip.origin or now < trip.departure_s - 1e-9:
                return "bus not at origin or trip not due"
            why = self._start_trip_refusal(x, now)
            if why is not None:
                return why
            if x.state == BusState.CHARGING:
                self.end_charging(x, now)
            self.status[k] = "started"
            x.state, x.trip, x.dest, x.location = BusState.ON_TRIP, k, trip.destination, None
            self.rec[k].update(bus_id=x.bus_id, actual_departure_s=now, soc_at_departure=x.soc)
            return None
        if isinstance(cmd, (Deadhead, CallSpare)):
            dh = self.instance.deadheads
            if cmd.to_location not in dh.index:
                return "unknown location"
            if x.state == BusState.CHARGING:
                self.end_charging(x, now)
            if cmd.to_location == x.location:
                return None
            x.dh_m = dh.leg(x.location, cmd.to_location).distance_m
            x.state, x.src, x.dest, x.location = BusState.DEADHEADING, x.location, cmd.to_location, None
            return None
        return "unknown command"

    # ------------------------------------------------------------------ truth reported by the executor
    def drive(self, x: LedgerBus, energy_j: float) -> None:
        """The bus drew ``energy_j`` from its pack while driving."""
        x.driven_j += energy_j

    def park(self, x: LedgerBus, energy_j: float) -> None:
        """The bus drew ``energy_j`` from its pack while standing unplugged (idle or stranded:
        its auxiliaries kept warm, or the standby load); where a day's energy goes besides
        driving and what the charger fed (docs/fair.md round 22)."""
        x.parked_j += energy_j

    def set_soc(self, x: LedgerBus, soc: float) -> None:
        x.soc = float(soc)

    def trip_done(self, x: LedgerBus, now: float, energy_j: float,
                  predicted_at_start_j: float = np.nan, *, served: bool = True) -> None:
        """The bus left its trip at ``now``; ``served`` False: it did not drive the whole route
        (SUMO teleported it), so the trip is ``not_served`` and the bus is free again."""
        k = x.trip
        self.status[k] = "served" if served else "not_served"
        self.rec[k].update(actual_arrival_s=now, actual_energy_kwh=energy_j / J_PER_KWH,
                           soc_at_arrival=x.soc,
                           predicted_energy_at_start_kwh=predicted_at_start_j / J_PER_KWH)
        # the dispatchers learn what the trip took from the SOC they budget (SOC x capacity), not
        # the terminal energy: in SUMO the plant's SOC falls 4-5 % more (scheduler.history.trips_from_day)
        drawn_j = (self.rec[k]["soc_at_departure"] - x.soc) * self.instance.fleet.battery.capacity_j
        x.last = (self.instance.timetable.trips[k].trip_id, float(drawn_j), now, float(energy_j))
        x.trips_served += int(served)
        x.arrived_s = now
        x.state, x.location = BusState.IDLE, x.dest

    def deadhead_done(self, x: LedgerBus) -> None:
        x.deadhead_m += x.dh_m
        x.state, x.location = BusState.IDLE, x.dest

    def strand(self, x: LedgerBus) -> None:
        """The pack hit soc_min while driving: the bus is out for the rest of the day."""
        if x.state == BusState.ON_TRIP:
            self.status[x.trip] = "stranded"
        x.state = BusState.STRANDED

    def charged(self, x: LedgerBus, gain_j: float, now: float, dt: float, aux_j: float = 0.0) -> None:
        """The charger delivered ``gain_j`` in ``[now, now + dt)``, of which ``aux_j`` fed the
        bus's own auxiliaries while plugged (the rest went into the pack)."""
        c = self.instance.charger(x.charger)
        x.charged_j += gain_j
        x.aux_plugged_j += aux_j
        x.cost_eur += gain_j / c.efficiency * float(self.instance.tariff.price_eur_per_j(now))
        if x.soc >= x.target - 1e-9:
            self.end_charging(x, now + dt)

    def end_charging(self, x: LedgerBus, now: float) -> None:
        self.plugs[x.charger] -= 1
        self.charge_rows.append(dict(bus_id=x.bus_id, charger_id=x.charger, start_s=x.charge_start,
                                     end_s=now, energy_kwh=(x.charged_j - x.charge_start_j) / J_PER_KWH))
        x.state, x.charger, x.auto = BusState.IDLE, None, False

    def account(self, dt: float) -> None:
        """Per-step statistics of every bus (minimum SOC, time below reserve)."""
        reserve = self.instance.fleet.battery.reserve_soc
        for x in self.buses:
            soc = x.soc
            if soc < x.min_soc:  # min(x.min_soc, soc), without the call
                x.min_soc = soc
            if soc < reserve:
                x.below_reserve_s += dt

    def sample_soc(self, now: float) -> None:
        self.soc_rows += [(x.bus_id, now, x.soc, x.state.value) for x in self.buses]

    def finished(self) -> bool:
        """No trip pending or under way, no bus driving, and every bus back at the depot (or
        stranded): the dispatchers' pull-in rule (:mod:`scheduler.dispatch_base`) brings them."""
        depot = self.instance.fleet.depot
        return all(s not in ("pending", "started") for s in self.status) and all(
            x.state == BusState.STRANDED or (x.state in (BusState.IDLE, BusState.CHARGING) and x.location == depot)
            for x in self.buses)

    # ------------------------------------------------------------------ results
    def book_chemical_energy(self, start_j, end_j) -> None:
        """The packs' chemical energy at the day's start and end [J], one value per bus in index
        order (the plant's OCV curve integrated to each SOC): the end state valued on what the
        cells hold rather than SOC x nominal capacity (docs/fair.md round 24)."""
        for x in self.buses:
            x.chemical_start_j, x.chemical_end_j = float(start_j[x.index]), float(end_j[x.index])

    def book_battery_losses(self, loss_j) -> None:
        """The packs' internal losses over the day [J], one value per bus in index order (the
        plant's truth; where a day has no plant, as in the replay, they stay 0)."""
        for x in self.buses:
            x.battery_loss_j = float(loss_j[x.index])

    def close(self, now: float) -> None:
        """End the day at ``now``: charging stops, and the SOC series gets its end-of-day sample."""
        for x in self.buses:
            if x.state == BusState.CHARGING:
                self.end_charging(x, now)
        if not self.soc_rows or self.soc_rows[-1][1] < now:
            self.sample_soc(now)

    def tables(self, mode: str, seed: int, traffic: str) -> DayResult:
        tt = self.instance.timetable
        cap_kwh = self.instance.fleet.battery.capacity_j / J_PER_KWH
        rows = []
        for k, trip in enumerate(tt.trips):
            r = self.rec[k]
            st = {"pending": "not_served", "started": "not_served"}.get(self.status[k], self.status[k])
            rows.append(dict(mode=mode, seed=seed, traffic=traffic, trip_id=trip.trip_id,
                             line_id=trip.line_id, direction=trip.direction, bus_id=r["bus_id"],
                             status=st, planned_departure_s=trip.departure_s,
                             actual_departure_s=r["actual_departure_s"],
                             departure_delay_s=r["actual_departure_s"] - trip.departure_s,
                             planned_arrival_s=trip.arrival_s, actual_arrival_s=r["actual_arrival_s"],
                             planned_energy_kwh=trip.planned_energy_j / J_PER_KWH,
                             actual_energy_kwh=r["actual_energy_kwh"],
                             predicted_energy_at_start_kwh=r["predicted_energy_at_start_kwh"],
                             wape_percent=100.0 * float(np.mean(r["err"])) if r["err"] else np.nan,
                             soc_at_departure=r["soc_at_departure"], soc_at_arrival=r["soc_at_arrival"],
                             distance_km=trip.distance_m / 1000.0, cancel_reason=r["cancel_reason"]))
        per_trip = pd.DataFrame(rows)
        per_bus = pd.DataFrame([dict(mode=mode, bus_id=x.bus_id, is_spare=x.is_spare,
                                     trips_served=x.trips_served,
                                     energy_driven_kwh=x.driven_j / J_PER_KWH,
                                     energy_charged_kwh=x.charged_j / J_PER_KWH,
                                     energy_parked_kwh=x.parked_j / J_PER_KWH,
                                     energy_aux_plugged_kwh=x.aux_plugged_j / J_PER_KWH,
                                     energy_battery_loss_kwh=x.battery_loss_j / J_PER_KWH,
                                     charging_cost_eur=x.cost_eur, deadhead_km=x.deadhead_m / 1000.0,
                                     min_soc=x.min_soc, minutes_below_reserve=x.below_reserve_s / 60.0,
                                     stranded=x.state == BusState.STRANDED,
                                     start_soc=x.soc0, end_soc=x.soc,
                                     start_stored_energy_kwh=x.soc0 * cap_kwh,
                                     end_stored_energy_kwh=x.soc * cap_kwh,
                                     start_chemical_energy_kwh=x.chemical_start_j / J_PER_KWH,
                                     end_chemical_energy_kwh=x.chemical_end_j / J_PER_KWH) for x in self.buses])
        soc = pd.DataFrame(self.soc_rows, columns=["bus_id", "time_s", "soc", "state"])
        soc.insert(0, "mode", mode)
        charging = pd.DataFrame(self.charge_rows,
                                columns=["bus_id", "charger_id", "start_s", "end_s", "energy_kwh"])
        charging.insert(0, "mode", mode)
        summary = summarize(per_trip, per_bus, mode=mode, seed=seed, traffic=traffic,
                            min_turnaround_s=self.rules.min_turnaround_s)
        summary.update(end_state(per_bus, self.valuation_eur_per_stored_kwh()))
        decisions = pd.DataFrame(self.decision_rows, columns=DECISION_COLUMNS)
        decisions.insert(0, "mode", mode)
        return DayResult(per_trip, per_bus, soc, charging, summary, self.rejected, self.max_plugs,
                         decisions)

    def valuation_eur_per_stored_kwh(self) -> float:
        """What one kWh more in the packs at the end of the day is worth [EUR/kWh]: the tariff's
        mean price over the service span (first departure to last planned arrival) divided by
        the chargers' mean efficiency (grid energy per stored energy); no chargers: the price."""
        tt = self.instance.timetable
        price = self.instance.tariff.mean_price_eur_per_kwh(float(tt.column("departure_s").min()),
                                                            float(tt.column("arrival_s").max()), n=96)
        eta = float(np.mean([c.efficiency for c in self.instance.chargers])) if self.instance.chargers else 1.0
        return price / eta
