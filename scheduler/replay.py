"""Pure replay executor: plays a service day without SUMO through the dispatch protocol.

Truth per trip (seeded): duration and energy = planned x traffic factors (``scheduler.traffic``);
energy is drawn linearly over the trip. Deadheads take the matrix time and energy. Chargers follow the
CC-CV physics of ``scheduler.charging`` and stop at the target SOC. The ECP stand-in predicts
E_trip = E_true (1 + eps (1 - progress)) and arrival = end + eps_a (1 - progress), eps ~ N(0, sigma)
per trip, so the error shrinks to zero at arrival. Every ``dt_s`` the executor observes, asks the
dispatcher for commands and applies them; invalid commands are rejected and listed in the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ecp.errors import InputError
from scheduler.charging import soc_after
from scheduler.metrics import summarize
from scheduler.model import J_PER_KWH, Instance
from scheduler.protocol import (BusObservation, BusState, CallSpare, CancelTrip, Deadhead, Dispatcher,
                                StartCharging, StartTrip, StopCharging)
from scheduler.traffic import TrafficScenario, traffic_scenario


@dataclass(frozen=True)
class ReplayConfig:
    dt_s: float = 10.0
    prediction_sigma: float = 0.08
    arrival_sigma_s: float = 120.0
    soc_sample_s: float = 60.0
    tail_s: float = 3 * 3600.0

    def __post_init__(self) -> None:
        if not 0 < self.dt_s <= 300:
            raise InputError(f"replay dt_s: must be in (0, 300], got {self.dt_s!r}")


@dataclass
class _Bus:
    bus_id: str
    is_spare: bool
    soc: float
    location: str | None
    state: BusState = BusState.IDLE
    trip: int = -1
    t0: float = 0.0
    t1: float = 0.0
    energy_j: float = 0.0
    used_j: float = 0.0
    dest: str | None = None
    charger: str | None = None
    target: float = 1.0
    charged_j: float = 0.0
    charge_start: float = 0.0
    charge_start_j: float = 0.0
    last: tuple | None = None
    cost_eur: float = 0.0
    deadhead_m: float = 0.0
    driven_j: float = 0.0
    below_reserve_s: float = 0.0
    min_soc: float = 1.0
    trips_served: int = 0
    src: str | None = None
    dh_m: float = 0.0


@dataclass
class ReplayResult:
    per_trip: pd.DataFrame
    per_bus: pd.DataFrame
    soc_series: pd.DataFrame
    charging: pd.DataFrame
    summary: dict
    rejected: list = field(default_factory=list)
    max_plugs_in_use: dict = field(default_factory=dict)


def replay(instance: Instance, dispatcher: Dispatcher, seed: int, traffic: str | TrafficScenario = "normal",
           config: ReplayConfig = ReplayConfig()) -> ReplayResult:
    """Play one day; see module docstring. Same seed and traffic -> same truth for every dispatcher."""
    tr = traffic_scenario(traffic)
    tt = instance.timetable
    b = instance.fleet.battery
    C = b.capacity_j
    rng = np.random.default_rng(seed)
    fd, fe = tr.draw(len(tt), rng)
    dur = (tt.column("arrival_s") - tt.column("departure_s")) * fd
    energy = tt.column("planned_energy_j") * fe
    eps_e = rng.normal(0.0, config.prediction_sigma, len(tt))
    eps_a = rng.normal(0.0, config.arrival_sigma_s, len(tt))
    dh = instance.deadheads
    buses = [_Bus(x, x.startswith("spare"), b.initial_soc, instance.fleet.depot) for x in instance.fleet.all_ids]
    by_id = {x.bus_id: x for x in buses}
    status = ["pending"] * len(tt)
    rec = [dict(bus_id=None, actual_departure_s=np.nan, actual_arrival_s=np.nan, actual_energy_kwh=np.nan,
                predicted_energy_at_start_kwh=np.nan, soc_at_departure=np.nan, soc_at_arrival=np.nan,
                cancel_reason="", err=[]) for _ in tt.trips]
    plugs = {c.charger_id: 0 for c in instance.chargers}
    max_plugs = dict(plugs)
    rejected, soc_rows, charge_rows = [], [], []
    dt = config.dt_s
    t = float(np.floor((tt.column("departure_s").min() - 3600.0) / dt) * dt)
    t_end = float(tt.column("arrival_s").max()) + config.tail_s
    next_sample = t

    def end_charging(x: _Bus, now: float) -> None:
        plugs[x.charger] -= 1
        charge_rows.append(dict(bus_id=x.bus_id, charger_id=x.charger, start_s=x.charge_start, end_s=now,
                                energy_kwh=(x.charged_j - x.charge_start_j) / J_PER_KWH))
        x.state, x.charger = BusState.IDLE, None

    def observe(x: _Bus, now: float) -> BusObservation:
        kw = dict(bus_id=x.bus_id, soc=float(np.clip(x.soc, 0.0, 1.0)), state=x.state, location=x.location,
                  energy_charged_j=x.charged_j, charger_id=x.charger)
        if x.last:
            kw.update(last_trip_id=x.last[0], last_trip_energy_j=x.last[1], last_trip_arrival_s=x.last[2])
        if x.state == BusState.ON_TRIP:
            k = x.trip
            prog = min(max((now - x.t0) / (x.t1 - x.t0), 0.0), 1.0)
            pe = x.energy_j * (1.0 + eps_e[k] * (1.0 - prog))
            rec[k]["err"].append(abs(pe - x.energy_j) / x.energy_j)
            kw.update(trip_id=tt.trips[k].trip_id, destination=x.dest, predicted_trip_energy_j=pe,
                      predicted_arrival_s=x.t1 + eps_a[k] * (1.0 - prog), energy_used_j=x.used_j)
        elif x.state == BusState.DEADHEADING:
            kw.update(destination=x.dest)
        return BusObservation(**kw)

    def apply(cmd, now: float) -> str | None:
        if isinstance(cmd, CancelTrip):
            k = tt.index.get(cmd.trip_id)
            if k is None or status[k] != "pending":
                return "trip not pending"
            status[k] = "cancelled"
            rec[k]["cancel_reason"] = cmd.reason
            return None
        x = by_id.get(cmd.bus_id)
        if x is None:
            return "unknown bus"
        if x.state not in (BusState.IDLE, BusState.CHARGING):
            return f"bus is {x.state.value}"
        if isinstance(cmd, StopCharging):
            if x.state == BusState.CHARGING:
                end_charging(x, now)
            return None
        if isinstance(cmd, StartCharging):
            c = next((c for c in instance.chargers if c.charger_id == cmd.charger_id), None)
            if c is None or c.location != x.location:
                return "bus not at that charger"
            if x.state == BusState.CHARGING or plugs[c.charger_id] >= c.points:
                return "no free plug"
            plugs[c.charger_id] += 1
            max_plugs[c.charger_id] = max(max_plugs[c.charger_id], plugs[c.charger_id])
            x.state, x.charger, x.target = BusState.CHARGING, c.charger_id, min(cmd.target_soc, b.soc_max)
            x.charge_start, x.charge_start_j = now, x.charged_j
            return None
        if isinstance(cmd, StartTrip):
            k = tt.index.get(cmd.trip_id)
            if k is None or status[k] != "pending":
                return "trip not pending"
            trip = tt.trips[k]
            if x.location != trip.origin or now < trip.departure_s - 1e-9:
                return "bus not at origin or trip not due"
            if x.state == BusState.CHARGING:
                end_charging(x, now)
            status[k] = "started"
            x.state, x.trip, x.t0, x.t1, x.energy_j, x.used_j = BusState.ON_TRIP, k, now, now + dur[k], energy[k], 0.0
            x.dest, x.location = trip.destination, None
            r = rec[k]
            r.update(bus_id=x.bus_id, actual_departure_s=now, soc_at_departure=x.soc,
                     predicted_energy_at_start_kwh=energy[k] * (1 + eps_e[k]) / J_PER_KWH)
            return None
        if isinstance(cmd, (Deadhead, CallSpare)):
            if cmd.to_location not in dh.index:
                return "unknown location"
            if x.state == BusState.CHARGING:
                end_charging(x, now)
            if cmd.to_location == x.location:
                return None
            leg = dh.leg(x.location, cmd.to_location)
            x.state, x.t0, x.t1, x.energy_j, x.used_j = BusState.DEADHEADING, now, now + leg.time_s, leg.energy_j, 0.0
            x.src, x.dest, x.location, x.dh_m = x.location, cmd.to_location, None, leg.distance_m
            return None
        return "unknown command"

    while t <= t_end:
        obs = [observe(x, t) for x in buses]
        dispatcher.observe(t, obs)
        for cmd in dispatcher.control(t):
            why = apply(cmd, t)
            if why is not None:
                rejected.append((t, cmd, why))
        if t >= next_sample:
            soc_rows += [(x.bus_id, t, x.soc, x.state.value) for x in buses]
            next_sample += config.soc_sample_s
        t_next = t + dt
        for x in buses:
            if x.state in (BusState.ON_TRIP, BusState.DEADHEADING):
                frac = min((t_next - x.t0) / (x.t1 - x.t0), 1.0)
                d = x.energy_j * frac - x.used_j
                x.used_j += d
                x.driven_j += d
                x.soc -= d / C
                if x.soc <= b.soc_min and frac < 1.0:
                    x.soc = b.soc_min  # the BMS cuts traction at the bottom of the usable window
                    if x.state == BusState.ON_TRIP:
                        status[x.trip] = "stranded"
                    x.state = BusState.STRANDED
                elif frac >= 1.0:
                    if x.state == BusState.ON_TRIP:
                        k = x.trip
                        status[k] = "served"
                        rec[k].update(actual_arrival_s=x.t1, actual_energy_kwh=x.energy_j / J_PER_KWH,
                                      soc_at_arrival=x.soc)
                        x.last = (tt.trips[k].trip_id, x.energy_j, x.t1)
                        x.trips_served += 1
                    else:
                        x.deadhead_m += x.dh_m
                    x.state, x.location = BusState.IDLE, x.dest
            elif x.state == BusState.CHARGING:
                c = instance.charger(x.charger)
                new = float(soc_after(x.soc, dt, c, C, x.target))
                gain = (new - x.soc) * C
                x.charged_j += gain
                x.cost_eur += gain / c.efficiency * float(instance.tariff.price_eur_per_j(t))
                x.soc = new
                if new >= x.target - 1e-9:
                    end_charging(x, t_next)
            x.min_soc = min(x.min_soc, x.soc)
            if x.soc < b.reserve_soc:
                x.below_reserve_s += dt
        t = t_next
        if all(s not in ("pending", "started") for s in status) and all(
                x.state in (BusState.IDLE, BusState.CHARGING, BusState.STRANDED) for x in buses):
            break
    for x in buses:
        if x.state == BusState.CHARGING:
            end_charging(x, t)
    return _tables(instance, dispatcher.mode, seed, tr.name, status, rec, buses, soc_rows, charge_rows,
                   rejected, max_plugs)


def _tables(instance, mode, seed, traffic, status, rec, buses, soc_rows, charge_rows, rejected, max_plugs):
    tt = instance.timetable
    rows = []
    for k, trip in enumerate(tt.trips):
        r = rec[k]
        st = {"pending": "not_served", "started": "not_served"}.get(status[k], status[k])
        rows.append(dict(mode=mode, seed=seed, traffic=traffic, trip_id=trip.trip_id, line_id=trip.line_id,
                         direction=trip.direction, bus_id=r["bus_id"], status=st,
                         planned_departure_s=trip.departure_s, actual_departure_s=r["actual_departure_s"],
                         departure_delay_s=r["actual_departure_s"] - trip.departure_s,
                         planned_arrival_s=trip.arrival_s, actual_arrival_s=r["actual_arrival_s"],
                         planned_energy_kwh=trip.planned_energy_j / J_PER_KWH,
                         actual_energy_kwh=r["actual_energy_kwh"],
                         predicted_energy_at_start_kwh=r["predicted_energy_at_start_kwh"],
                         wape_percent=100.0 * float(np.mean(r["err"])) if r["err"] else np.nan,
                         soc_at_departure=r["soc_at_departure"], soc_at_arrival=r["soc_at_arrival"],
                         distance_km=trip.distance_m / 1000.0, cancel_reason=r["cancel_reason"]))
    per_trip = pd.DataFrame(rows)
    per_bus = pd.DataFrame([dict(mode=mode, bus_id=x.bus_id, is_spare=x.is_spare, trips_served=x.trips_served,
                                 energy_driven_kwh=x.driven_j / J_PER_KWH, energy_charged_kwh=x.charged_j / J_PER_KWH,
                                 charging_cost_eur=x.cost_eur, deadhead_km=x.deadhead_m / 1000.0, min_soc=x.min_soc,
                                 minutes_below_reserve=x.below_reserve_s / 60.0,
                                 stranded=x.state == BusState.STRANDED) for x in buses])
    soc = pd.DataFrame(soc_rows, columns=["bus_id", "time_s", "soc", "state"])
    soc.insert(0, "mode", mode)
    charging = pd.DataFrame(charge_rows, columns=["bus_id", "charger_id", "start_s", "end_s", "energy_kwh"])
    charging.insert(0, "mode", mode)
    summary = summarize(per_trip, per_bus, mode=mode, seed=seed, traffic=traffic)
    return ReplayResult(per_trip, per_bus, soc, charging, summary, rejected, max_plugs)
