"""Summary metrics of one simulated day from the per-trip and per-bus tables (pure functions).

per_trip columns used: status (served/cancelled/stranded/not_served), departure_delay_s, wape_percent.
per_bus columns used: is_spare, trips_served, min_soc, minutes_below_reserve, stranded,
energy_driven_kwh, energy_charged_kwh, energy_parked_kwh, energy_aux_plugged_kwh,
energy_battery_loss_kwh (the last three optional: 0 where a day books none), charging_cost_eur,
deadhead_km.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

SUMMARY_KEYS = ("mode", "trips_planned", "trips_served", "trips_cancelled", "late_departures_1min",
                "late_departures_3min", "mean_departure_delay_s", "p95_departure_delay_s", "buses_used",
                "spares_used", "min_soc", "bus_minutes_below_reserve", "stranded_buses", "energy_driven_kwh",
                "energy_charged_kwh", "energy_parked_kwh", "energy_aux_plugged_kwh", "energy_battery_loss_kwh",
                "charging_cost_eur", "deadhead_km", "wape_mean_percent", "seed", "traffic",
                "layover_violations", "end_stored_energy_kwh", "stored_energy_change_kwh",
                "net_charging_cost_eur", "stored_energy_value_eur_per_kwh", "chemical_energy_change_kwh",
                "net_charging_cost_chemical_eur")


def layover_violations(per_trip: pd.DataFrame, min_turnaround_s: float) -> int:
    """Served trips that departed less than ``min_turnaround_s`` after their bus arrived from its
    previous served trip."""
    served = per_trip[per_trip["status"] == "served"].sort_values("actual_departure_s")
    n = 0
    for _, g in served.groupby("bus_id"):
        gap = g["actual_departure_s"].to_numpy(float)[1:] - g["actual_arrival_s"].to_numpy(float)[:-1]
        n += int((gap < min_turnaround_s - 1e-6).sum())
    return n


def end_state(per_bus: pd.DataFrame, eur_per_stored_kwh: float) -> dict:
    """Energy left in the packs and the charging cost net of its change.

    Notes
    -----
    net_charging_cost = charging_cost - (E_end - E_start) * v, with v the value of one stored kWh
    (the ledger uses the tariff's mean price over the service span over the chargers' mean
    efficiency), so a day that ends with fuller packs is not charged for energy it still holds.
    The ``chemical`` pair values the change of what the cells hold instead (the plant's OCV
    curve integrated between the SOCs, booked by the co-simulation): SOC x nominal capacity
    overstates a pack's deficit low in its range, where the OCV is below its mean (by 3.2 kWh
    of a 15.5 kWh gap on round 24's days); NaN where a day has no plant.
    per_bus columns used: start_stored_energy_kwh, end_stored_energy_kwh, charging_cost_eur,
    start_chemical_energy_kwh and end_chemical_energy_kwh (optional).
    """
    end = float(per_bus["end_stored_energy_kwh"].sum())
    change = end - float(per_bus["start_stored_energy_kwh"].sum())
    cost = float(per_bus["charging_cost_eur"].sum())
    booked = "end_chemical_energy_kwh" in per_bus and per_bus["end_chemical_energy_kwh"].notna().all() \
        and per_bus["start_chemical_energy_kwh"].notna().all()
    chem = (float(per_bus["end_chemical_energy_kwh"].sum() - per_bus["start_chemical_energy_kwh"].sum())
            if booked else math.nan)
    return {"end_stored_energy_kwh": end, "stored_energy_change_kwh": change,
            "net_charging_cost_eur": cost - change * eur_per_stored_kwh,
            "stored_energy_value_eur_per_kwh": float(eur_per_stored_kwh),
            "chemical_energy_change_kwh": chem,
            "net_charging_cost_chemical_eur": cost - chem * eur_per_stored_kwh}


def summarize(per_trip: pd.DataFrame, per_bus: pd.DataFrame, mode: str, seed: int, traffic: str,
              min_turnaround_s: float = 0.0) -> dict:
    """The results-contract summary (keys in ``SUMMARY_KEYS`` but the end-state ones, which
    :func:`end_state` adds); NaN where a quantity is undefined."""
    served = per_trip[per_trip["status"] == "served"]
    delay = served["departure_delay_s"].to_numpy(dtype=float)
    wape = per_trip["wape_percent"].to_numpy(dtype=float)
    wape = wape[np.isfinite(wape)]
    used = per_bus[per_bus["trips_served"] > 0]
    out = {
        "mode": mode,
        "trips_planned": int(len(per_trip)),
        "trips_served": int(len(served)),
        "trips_cancelled": int((per_trip["status"] == "cancelled").sum()),
        "late_departures_1min": int((delay > 60.0).sum()),
        "late_departures_3min": int((delay > 180.0).sum()),
        "mean_departure_delay_s": float(delay.mean()) if len(delay) else math.nan,
        "p95_departure_delay_s": float(np.percentile(delay, 95)) if len(delay) else math.nan,
        "buses_used": int(len(used)),
        "spares_used": int(used["is_spare"].sum()),
        "min_soc": float(per_bus["min_soc"].min()),
        "bus_minutes_below_reserve": float(per_bus["minutes_below_reserve"].sum()),
        "stranded_buses": int(per_bus["stranded"].sum()),
        "energy_driven_kwh": float(per_bus["energy_driven_kwh"].sum()),
        "energy_charged_kwh": float(per_bus["energy_charged_kwh"].sum()),
        **{k: float(per_bus[k].sum()) if k in per_bus else 0.0
           for k in ("energy_parked_kwh", "energy_aux_plugged_kwh", "energy_battery_loss_kwh")},
        "charging_cost_eur": float(per_bus["charging_cost_eur"].sum()),
        "deadhead_km": float(per_bus["deadhead_km"].sum()),
        "wape_mean_percent": float(wape.mean()) if len(wape) else math.nan,
        "seed": int(seed),
        "traffic": str(traffic),
        "layover_violations": layover_violations(per_trip, min_turnaround_s),
    }
    return out
