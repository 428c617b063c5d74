"""Replay a recorded trace through the on-line predictor, without SUMO."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .errors import InputError
from .metrics import wape_at_points_percent
from .online import OnlineECP
from .params import BusParams
from .route import Route

#: Columns of a trace, one row per sample: name -> meaning and unit.
TRACE_COLUMNS = {
    "time_s": "sample time [s], increasing",
    "lon_deg": "GPS longitude [deg]",
    "lat_deg": "GPS latitude [deg]",
    "speed_mps": "vehicle speed [m/s]",
    "voltage_v": "traction inverter DC voltage [V]",
    "current_a": "traction inverter DC current [A], positive when drawing",
    "mass_ecas_kg": "ECAS weight estimate [kg]",
    "standstill": "vehicle standing still (bool)",
    "kneeling": "suspension kneeled (bool)",
    "pedal_pressed": "accelerator pedal pressed (bool)",
}


def read_trace(path) -> pd.DataFrame:
    """Read a trace from Parquet or CSV and check its columns."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: trace file not found")
    try:
        df = pd.read_parquet(p) if p.suffix == ".parquet" else pd.read_csv(p)
    except Exception as exc:
        raise InputError(f"{p}: cannot read trace ({type(exc).__name__}: {exc})") from None
    missing = [c for c in TRACE_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"{p}: trace lacks column {missing[0]!r}")
    return df


def replay_trace(route: Route, trace: pd.DataFrame, params: BusParams = BusParams(),
                 **ecp_options) -> pd.DataFrame:
    """Feed every row of ``trace`` to a fresh :class:`OnlineECP`; one output row per sample.

    Returns
    -------
    DataFrame: time_s, point_index, distance_m, offset_m, speed_mps, mass_kg, energy_consumed_j,
    energy_remaining_j, energy_trip_j, flag_bits.
    """
    missing = [c for c in TRACE_COLUMNS if c not in trace.columns]
    if missing:
        raise InputError(f"replay_trace: trace lacks column {missing[0]!r}")
    ecp = OnlineECP(route, params, **ecp_options)
    cols = [trace[c].to_numpy() for c in TRACE_COLUMNS]
    rows = [ecp.update(float(t), float(lo), float(la), float(v), float(u), float(i), float(m),
                       bool(s), bool(k), bool(p))
            for t, lo, la, v, u, i, m, s, k, p in zip(*cols)]
    return pd.DataFrame(rows, columns=rows[0]._fields if rows else None)


def trip_wape_percent(estimates: pd.DataFrame, route: Route) -> float:
    """WAPE (17) of a replayed trip over the route's points; the last consumed energy is the
    trip's measured energy."""
    final = float(estimates["energy_consumed_j"].iloc[-1])
    return wape_at_points_percent(route.distance_m - route.distance_m[0],
                                  estimates["distance_m"].to_numpy(),
                                  estimates["energy_trip_j"].to_numpy(), final)
