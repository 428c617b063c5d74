"""A planning history: what the static plan takes from ordinary days instead of the ECP.

Ordinary days (simulated with seeds disjoint from the evaluated ones) give, per line and time
band of the planned departure, the running times and battery energies (traction plus the
auxiliaries on the trip) of the trips that drove their whole route, and the draw of parked
buses. The planner takes a percentile of each (``[planning] running_time_percentile``,
``energy_percentile``) and plans the day on them (:func:`planning_instance`).

Bands are ``band_s`` wide from midnight; a band with fewer than ``min_trips`` trips of the line
takes the line's all-day percentile.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from ecp.errors import InputError
from scheduler.model import Instance, Timetable
from scheduler.plan import StaticPlanConfig
from ebus.glossary import J_PER_KWH

#: columns a history trip table needs (one row per trip of an ordinary day)
HISTORY_TRIP_COLUMNS = ("line_id", "planned_departure_s", "running_time_s", "battery_energy_j")


@dataclass(frozen=True, eq=False)
class PlanningHistory:
    """The trips and parked draw of ordinary days, and the seeds that made them."""

    trips: pd.DataFrame
    parked_power_w: float
    seeds: tuple[int, ...]

    def __post_init__(self) -> None:
        missing = [c for c in HISTORY_TRIP_COLUMNS if c not in self.trips.columns]
        if missing:
            raise InputError(f"planning history trips: missing column {missing[0]!r}")
        if self.trips.empty:
            raise InputError("planning history trips: no trips")
        if not (np.isfinite(self.parked_power_w) and self.parked_power_w >= 0.0):
            raise InputError(f"planning history parked_power_w: must be >= 0, got {self.parked_power_w!r}")

    def check_disjoint(self, evaluated_seeds) -> None:
        """The history must not share a seed with the days it is evaluated on."""
        common = sorted(set(self.seeds) & set(int(s) for s in evaluated_seeds))
        if common:
            raise InputError(f"planning history: seed {common[0]} is also an evaluated seed")


def band_table(history: PlanningHistory, running_time_percentile: float, energy_percentile: float,
               band_s: float = 3600.0) -> pd.DataFrame:
    """Per line and band: n_trips, running_time_s and battery_energy_j at the percentiles."""
    t = history.trips
    band = np.floor(t["planned_departure_s"].to_numpy(float) / band_s).astype(int)
    g = t.assign(band=band).groupby(["line_id", "band"])
    out = g.agg(n_trips=("running_time_s", "size"),
                running_time_s=("running_time_s", lambda v: np.percentile(v, running_time_percentile)),
                battery_energy_j=("battery_energy_j", lambda v: np.percentile(v, energy_percentile)))
    out = out.reset_index()
    out.insert(2, "band_start_s", out["band"] * band_s)
    return out.drop(columns="band")


def history_trip_values(instance: Instance, history: PlanningHistory, running_time_percentile: float,
                        energy_percentile: float, band_s: float = 3600.0,
                        min_trips: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Running time [s] and battery energy [J] to plan every timetabled trip on."""
    t = history.trips
    bands = band_table(history, running_time_percentile, energy_percentile, band_s)
    key = {(r.line_id, r.band_start_s): r for r in bands.itertuples() if r.n_trips >= min_trips}
    day = {}
    for line, g in t.groupby("line_id"):
        day[line] = (float(np.percentile(g["running_time_s"], running_time_percentile)),
                     float(np.percentile(g["battery_energy_j"], energy_percentile)))
    run, energy = [], []
    for trip in instance.timetable.trips:
        r = key.get((trip.line_id, np.floor(trip.departure_s / band_s) * band_s))
        if r is not None:
            run.append(r.running_time_s)
            energy.append(r.battery_energy_j)
        elif trip.line_id in day:
            run.append(day[trip.line_id][0])
            energy.append(day[trip.line_id][1])
        else:
            raise InputError(f"planning history: no trips of line {trip.line_id!r}")
    return np.array(run), np.array(energy)


def planning_instance(instance: Instance, config: StaticPlanConfig,
                      history: PlanningHistory | None = None, band_s: float = 3600.0) -> Instance:
    """The instance the day is planned and dispatched on.

    ``energy_source = "ecp"``: ``instance`` unchanged. ``"history"``: every trip's planned energy
    is the history's ``energy_percentile`` of its line and band, its planned arrival its departure
    plus the ``running_time_percentile`` running time (the operator's scheduled running time);
    departures are unchanged. Both dispatchers then see the same planned values.
    """
    if config.energy_source == "ecp":
        return instance
    if history is None:
        raise InputError("[planning] energy_source = \"history\": no planning history given")
    run, energy = history_trip_values(instance, history, config.running_time_percentile,
                                      config.energy_percentile, band_s)
    b = instance.fleet.battery
    usable = (b.soc_max - b.soc_min) * b.capacity_j
    trips = tuple(replace(t, arrival_s=t.departure_s + float(r), planned_energy_j=float(min(e, usable)))
                  for t, r, e in zip(instance.timetable.trips, run, energy))
    return replace(instance, timetable=Timetable(trips))


def plan_config_with_history(config: StaticPlanConfig, history: PlanningHistory | None) -> StaticPlanConfig:
    """The planning model of a day planned on ``history`` (``energy_source = "history"``).

    The history's percentile is the margin, so ``safety_margin`` (a factor on the ECP's empty-road
    energy) becomes 1: the plan, and the static executor's checks, take the P95 energy as it is.
    Before 24 Dec 2026 the factor was applied on top (P95 x 1.15 on the built-in scenarios), against
    what the key's documentation said. The parked draw comes from the history (unless set)."""
    if config.energy_source != "history" or history is None:
        return config
    parked_w = history.parked_power_w if config.parked_power_w == 0.0 else config.parked_power_w
    return replace(config, safety_margin=1.0, parked_power_w=parked_w)


def trips_from_day(per_trip: pd.DataFrame, capacity_j: float | None = None) -> pd.DataFrame:
    """History rows of a simulated day's trip table: served trips (that drove the whole route,
    where the table says), running time = actual arrival - actual departure, battery energy =
    what the trip took from the pack's state of charge, ``(soc_at_departure - soc_at_arrival) x
    capacity_j``, when ``capacity_j`` is given and the table has both SOCs, else
    ``energy_battery_true_kwh`` (SUMO) or ``actual_energy_kwh`` (replay).

    The plan budgets SOC x capacity, and in SUMO the plant's SOC falls 1.04-1.05 times the
    energy at the pack's terminals (the pack's internal loss and a terminal voltage below the
    nominal one that turns charge into energy; measured in docs/fair.md round 16), so a history
    of terminal energies plans every trip 4-5 % short; a replayed day's SOC falls by exactly its
    energy, so both give the same there."""
    ok = per_trip["status"] == "served"
    if "drove_whole_route" in per_trip:
        ok &= per_trip["drove_whole_route"].fillna(False).astype(bool)
    d = per_trip[ok]
    if capacity_j is not None and {"soc_at_departure", "soc_at_arrival"} <= set(d.columns):
        energy_j = (d["soc_at_departure"] - d["soc_at_arrival"]).to_numpy(float) * capacity_j
    else:
        col = "energy_battery_true_kwh" if "energy_battery_true_kwh" in d else "actual_energy_kwh"
        energy_j = d[col].to_numpy(float) * J_PER_KWH
    return pd.DataFrame({"line_id": d["line_id"].to_numpy(),
                         "planned_departure_s": d["planned_departure_s"].to_numpy(float),
                         "running_time_s": (d["actual_arrival_s"] - d["actual_departure_s"]).to_numpy(float),
                         "battery_energy_j": energy_j})


def parked_power_from_soc(soc_series: pd.DataFrame, capacity_j: float,
                          layover_s: float | None = None) -> float:
    """Mean pack draw of idle (parked, not charging) buses [W] from a day's SOC samples: the SOC
    drop between consecutive samples of a bus idle at both, over their time.

    ``layover_s`` (the parked rule's ``keep_warm_s``): only the samples within that time after a
    bus came back from a trip (its layover draw, the planner's ``parked_power_w``; the standby
    after it is the rule's own); buses idle since the start of the day are left out."""
    drops, spans = [], []
    for _, g in soc_series.sort_values("time_s").groupby("bus_id"):
        state = g["state"].to_numpy()
        idle = state == "idle"
        if layover_s is not None:
            t = g["time_s"].to_numpy(float)
            back = np.full(len(t), np.nan)  # time of the first idle sample after a trip
            for k in range(1, len(t)):
                if idle[k]:
                    back[k] = t[k] if state[k - 1] == "on_trip" else back[k - 1]
            idle = idle & np.isfinite(back) & (t - np.nan_to_num(back, nan=np.inf) <= layover_s)
        both = idle[1:] & idle[:-1]
        ds = -np.diff(g["soc"].to_numpy(float))[both]
        dt = np.diff(g["time_s"].to_numpy(float))[both]
        drops.append(ds)
        spans.append(dt)
    span = float(np.sum(np.concatenate(spans))) if spans else 0.0
    if span <= 0:
        return 0.0
    return max(float(np.sum(np.concatenate(drops))) * capacity_j / span, 0.0)
