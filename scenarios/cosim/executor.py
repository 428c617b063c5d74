"""A service day in SUMO under a dispatcher: the co-simulation as an executor of the dispatch
protocol (:mod:`scheduler.protocol`), with the same rules and tables as the pure replay
(:class:`scheduler.ledger.FleetLedger`).

Each step: SUMO moves the buses that drive trips (:class:`scenarios.cosim.engine.Engine`),
the plant updates every battery (driving, laying over, charging), the ledger books it. Every
``observe_interval_s`` the dispatcher observes all buses (SOC, state, and for buses on a trip
the on-line ECP's trip energy and arrival) and its commands are applied: the bus that serves a
trip is the bus that drives it in SUMO.

The ECP's E_trip is traction energy (the paper's model). The dispatcher plans with battery
energy, so the observation adds the bus's auxiliary (HVAC) draw, which its BMS measures, over
the trip's elapsed and predicted remaining time. The scenario's prediction mode
(:class:`scenarios.modes.OnlineModes`) turns the bus's ECP estimate into that prediction, and
its P90 where the mode has one; the learned modes learn from the day's completed trips.
A deadhead (pull-out from the depot, repositioning, a detour to a charger, pull-in) is driven
in SUMO too: the empty bus on the leg's bus path, its energy the plant's truth step by step,
its end when SUMO has it arrive (:meth:`scenarios.cosim.engine.Engine.start_deadhead`); the
deadhead matrix's planned time and energy are what the dispatchers planned with.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ebus.glossary import J_PER_KWH
from scheduler.execute import apply_commands
from scheduler.ledger import DayResult, FleetLedger
from scheduler.model import Instance
from scheduler.protocol import BusState, Dispatcher

from scenarios.modes import OnlineModes, TripSeries

from .engine import Engine, EngineResult

#: SOC samples for the day's SOC plot [s].
SOC_SAMPLE_S = 60.0

# the states as module constants: an enum member looked up on its class costs 130 ns, and the
# per-step loops below compare every bus's state several times a step (226 buses on a full day)
_IDLE, _ON_TRIP, _CHARGING = BusState.IDLE, BusState.ON_TRIP, BusState.CHARGING
_DEADHEADING, _STRANDED = BusState.DEADHEADING, BusState.STRANDED


@dataclass
class DayRun:
    """A finished day: the scheduling tables, the co-simulation's own tables, and what the
    prediction mode told the dispatcher at each trip's first observation (trip_id,
    predicted_battery_at_start_kwh, predicted_p90_at_start_kwh)."""

    day: DayResult
    engine: EngineResult
    predictions: pd.DataFrame


class _Day:
    """The state of one dispatched day in SUMO; :func:`run_day` drives it step by step."""

    def __init__(self, engine: Engine, instance: Instance, modes: OnlineModes) -> None:
        self.engine, self.instance, self.modes = engine, instance, modes
        self.ledger = FleetLedger(instance, initial_soc=engine.plant.soc)
        self.index = np.array([x.index for x in self.ledger.buses], dtype=np.int64)
        self.tt = instance.timetable
        self.dt = engine.setup.step_length_s
        self.traction_sensor = engine.setup.sensors.current_location == "traction_inverter"
        self.started_at: dict[int, float] = {}
        self.aux_w = np.array([b.steady_aux_power_w for b in engine.buses])
        self.bus_of_vehicle: dict[str, int] = {}
        self.first: dict[str, tuple] = {}  # trip_id -> the prediction at its first observation
        self.polled = None

    def prediction(self, x, now: float) -> tuple[float, float | None, float, float]:
        """What the dispatcher is told about bus ``x`` on its trip (the mode's prediction)."""
        log = self.engine.on_trip(x.index)
        trip = self.tt.trips[x.trip]
        est = log.ecp.last if log is not None else None
        if est is None:  # added, not yet inserted into the traffic
            return trip.planned_energy_j, None, now + trip.duration_s, 0.0
        # a battery-side current sensor already measures the auxiliaries
        elapsed = now - self.started_at.get(x.index, now) if self.traction_sensor else 0.0
        p = self.modes.predict(log.line_id, est, elapsed, float(self.aux_w[x.index]))
        self.first.setdefault(log.trip_id, (p.energy_trip_j, p.energy_trip_p90_j))
        return p.energy_trip_j, p.energy_trip_p90_j, now + p.time_remaining_s, log.battery_true_j

    def control(self, dispatcher: Dispatcher, now: float) -> None:
        """The shared command step; a bus sent on a trip starts driving it in SUMO."""
        for x, state in apply_commands(self.ledger, dispatcher, now, self.prediction):
            if state == BusState.ON_TRIP:
                trip = self.tt.trips[x.trip]
                self.bus_of_vehicle[self.engine.start_trip(x.index, trip.line_id, trip.trip_id)] = x.index
            elif state == BusState.DEADHEADING:
                self.engine.start_deadhead(x.index, x.src, x.dest)
            if state in (BusState.ON_TRIP, BusState.DEADHEADING):
                self.started_at[x.index] = now

    def step(self) -> None:
        """One SUMO and plant step with the chargers' power and the parked-bus auxiliary rule;
        books the trips that ended."""
        power = self.engine.charger_power_w
        power[:] = 0.0
        for x in self.ledger.buses:
            if x.state == _CHARGING:
                # the grid draws power_w; the bus's terminals get power_w * efficiency
                c = self.instance.charger(x.charger)
                power[x.index] = c.power_w * c.efficiency
        self.parked_aux()
        for row in self.engine.step():
            x = self.ledger.buses[self.bus_of_vehicle.pop(row["vehicle_id"])]
            if row["finished"] and row["samples"] >= 2:
                self.modes.trip_done(TripSeries.from_samples(
                    row["line_id"], self.engine.samples(row["trip_id"]), float(self.aux_w[x.index])))
            if x.state == BusState.ON_TRIP:
                self.ledger.set_soc(x, self.engine.plant.soc[x.index])
                self.ledger.trip_done(x, row["arrival_s"], row["energy_battery_true_kwh"] * J_PER_KWH,
                                      predicted_at_start_j=row["predicted_at_start_kwh"] * J_PER_KWH,
                                      served=bool(row["finished"]))
        for row in self.engine.ended_deadheads:
            x = self.ledger.buses[self.engine.bus_ids.index(row["bus_id"])]
            if x.state == BusState.DEADHEADING:
                self.ledger.deadhead_done(x)
        live, probe = self.modes.live, self.engine.last_probe
        if live is not None and probe is not None and probe is not self.polled:
            self.polled = probe
            live.update(*probe)

    def parked_aux(self) -> None:
        """Which standing buses switch their auxiliaries off this step (``setup.parked``):
        idle or stranded buses whose rule says off; a charging bus is plugged in (its
        auxiliaries run on the charger), a driving one runs them."""
        now, rule, off = self.engine.time_s, self.engine.setup.parked, self.engine.aux_off
        buses = self.ledger.buses
        states = [x.state for x in buses]
        standing = np.array([st == _IDLE or st == _STRANDED for st in states])
        parked_s = now - np.array([x.arrived_s for x in buses])  # inf: not driven yet
        plugged = np.array([st == _CHARGING for st in states])
        off[self.index] = standing & ~rule.hvac_on(parked_s, plugged)

    def book(self) -> None:
        """The plant's truth of the step into the ledger, bus by bus."""
        truth, now, ledger = self.engine.last_truth, self.engine.time_s, self.ledger
        # plain floats once: a numpy scalar read per bus and value cost more than the booking
        soc, energy_j = self.engine.plant.soc.tolist(), truth.step_energy_j.tolist()
        soc_min = self.instance.fleet.battery.soc_min
        for x in ledger.buses:
            i = x.index
            ledger.set_soc(x, soc[i])
            state = x.state
            if state == _ON_TRIP:
                ledger.drive(x, energy_j[i])
                if soc[i] <= soc_min:
                    self.engine.abandon_trip(i)
                    ledger.strand(x)
            elif state == _CHARGING:
                # what the charger delivered at the terminals: the pack's intake (the plant's
                # terminal energy, negative when charging) plus the bus's own auxiliaries
                aux_j = float(truth.aux_power_w[i]) * self.dt
                fed = aux_j - energy_j[i]
                ledger.charged(x, max(fed, 0.0), now, self.dt, aux_j=min(aux_j, max(fed, 0.0)))
            elif state == _DEADHEADING:
                ledger.drive(x, energy_j[i])
                if soc[i] <= soc_min:
                    self.engine.abandon_deadhead(i)
                    ledger.strand(x)
            else:  # standing unplugged: the parked-bus rule's draw (parked_aux)
                ledger.park(x, energy_j[i])
        ledger.account(self.dt)

    def predictions(self) -> pd.DataFrame:
        return pd.DataFrame([(tid, e / J_PER_KWH, np.nan if p90 is None else p90 / J_PER_KWH)
                             for tid, (e, p90) in self.first.items()],
                            columns=["trip_id", "predicted_battery_at_start_kwh", "predicted_p90_at_start_kwh"])


def _battery_loss_j(engine: Engine) -> np.ndarray:
    """The packs' internal losses so far [J] per bus (the plant's running total; zeros before
    its first step)."""
    truth = engine.last_truth
    return np.zeros(engine.setup.n_buses) if truth is None else truth.battery_loss_j.copy()


def run_day(engine: Engine, instance: Instance, dispatcher: Dispatcher, *,
            observe_interval_s: float, seed: int, traffic: str, progress=None,
            modes: OnlineModes | None = None) -> DayRun:
    """Play the day in SUMO until every trip is done or the engine's ``end_s``; see the module
    docstring.

    ``modes`` None predicts in the paper's mode."""
    day = _Day(engine, instance, modes if modes is not None else OnlineModes("paper", engine.route))
    loss0_j = _battery_loss_j(engine)
    chemical0_j = engine.plant.battery.stored_energy_j(engine.plant.soc)
    next_obs = next_sample = engine.time_s
    last_departure = float(instance.timetable.column("departure_s").max())
    while engine.time_s < engine.setup.end_s:
        if engine.time_s >= next_obs:
            day.control(dispatcher, engine.time_s)
            next_obs += observe_interval_s
        day.step()
        day.book()
        now = engine.time_s
        if now >= next_sample:
            day.ledger.sample_soc(now)
            next_sample += SOC_SAMPLE_S
        if progress is not None:
            progress(now)
        if now > last_departure and day.ledger.finished():
            break
    day.ledger.book_battery_losses(_battery_loss_j(engine) - loss0_j)
    day.ledger.book_chemical_energy(chemical0_j, engine.plant.battery.stored_energy_j(engine.plant.soc))
    day.ledger.close(engine.time_s)
    result = engine.result()
    dh = instance.deadheads
    result.deadheads["planned_time_s"] = [float(dh.time_s[dh.idx(a), dh.idx(b)]) for a, b in
                                          zip(result.deadheads["from_stop"], result.deadheads["to_stop"])]
    return DayRun(day.ledger.tables(dispatcher.mode, seed, traffic), result, day.predictions())
