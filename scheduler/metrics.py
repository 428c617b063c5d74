"""Summary metrics of one simulated day from the per-trip and per-bus tables (pure functions).

per_trip columns used: status (served/cancelled/stranded/not_served), departure_delay_s, wape_percent.
per_bus columns used: is_spare, trips_served, min_soc, minutes_below_reserve, stranded,
energy_driven_kwh, energy_charged_kwh, charging_cost_eur, deadhead_km.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

SUMMARY_KEYS = ("mode", "trips_planned", "trips_served", "trips_cancelled", "late_departures_1min",
                "late_departures_3min", "mean_departure_delay_s", "p95_departure_delay_s", "buses_used",
                "spares_used", "min_soc", "bus_minutes_below_reserve", "stranded_buses", "energy_driven_kwh",
                "energy_charged_kwh", "charging_cost_eur", "deadhead_km", "wape_mean_percent", "seed", "traffic")


def summarize(per_trip: pd.DataFrame, per_bus: pd.DataFrame, mode: str, seed: int, traffic: str) -> dict:
    """The results-contract summary (keys in ``SUMMARY_KEYS``); NaN where a quantity is undefined."""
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
        "charging_cost_eur": float(per_bus["charging_cost_eur"].sum()),
        "deadhead_km": float(per_bus["deadhead_km"].sum()),
        "wape_mean_percent": float(wape.mean()) if len(wape) else math.nan,
        "seed": int(seed),
        "traffic": str(traffic),
    }
    return out
