"""Timetables from a headway specification or from a trips table (e.g. the GTFS import's DataFrame)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from ecp.errors import InputError
from scheduler.model import Timetable, Trip


@dataclass(frozen=True)
class HeadwayBand:
    """Departures every ``headway_s`` from ``start_s`` (inclusive) to ``end_s`` (exclusive)."""

    start_s: float
    end_s: float
    headway_s: float

    def __post_init__(self) -> None:
        if not (0 <= self.start_s < self.end_s) or not self.headway_s > 0:
            raise InputError(f"headway band {self.start_s}-{self.end_s}: needs 0 <= start < end and headway > 0")


@dataclass(frozen=True)
class LineSpec:
    """One line, both directions: direction 0 runs ``terminal_a`` -> ``terminal_b``."""

    line_id: str
    terminal_a: str
    terminal_b: str
    bands: tuple[HeadwayBand, ...]
    running_time_s: float
    distance_m: float
    energy_j: float

    def __post_init__(self) -> None:
        if not self.bands:
            raise InputError(f"line {self.line_id} bands: at least one headway band is required")
        if self.running_time_s <= 0 or self.distance_m < 0 or self.energy_j < 0:
            raise InputError(f"line {self.line_id}: running_time_s must be > 0, distance_m and energy_j >= 0")


def timetable_from_headways(lines: Sequence[LineSpec]) -> Timetable:
    trips = []
    for ln in lines:
        for d, (o, t) in enumerate(((ln.terminal_a, ln.terminal_b), (ln.terminal_b, ln.terminal_a))):
            n = 0
            for band in ln.bands:
                for dep in np.arange(band.start_s, band.end_s, band.headway_s):
                    trips.append(Trip(f"{ln.line_id}_{d}_{n:04d}", ln.line_id, d, float(dep),
                                      float(dep + ln.running_time_s), o, t, ln.distance_m, ln.energy_j))
                    n += 1
    return Timetable(tuple(trips))


TRIP_COLUMNS = ("trip_id", "route_id", "direction_id", "departure_time_s", "arrival_time_s", "first_stop_id",
                "last_stop_id")


def timetable_from_trips(df: pd.DataFrame, distance_m: Callable[[pd.Series], float],
                         energy_j: Callable[[pd.Series], float], terminal_of: Callable[[str], str] = str) -> Timetable:
    """Timetable from a trips table with ``TRIP_COLUMNS``.

    ``distance_m`` / ``energy_j`` give each trip's length and ECP empty-road energy (e.g. from the route
    geometry); ``terminal_of`` maps stop ids to terminal names of the deadhead matrix.
    """
    missing = [c for c in TRIP_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"trips table: missing column {missing[0]!r}")
    if df.empty:
        raise InputError("trips table: has no rows")
    trips = []
    for _, r in df.iterrows():
        trips.append(Trip(str(r["trip_id"]), str(r["route_id"]), int(r["direction_id"]), float(r["departure_time_s"]),
                          float(r["arrival_time_s"]), terminal_of(str(r["first_stop_id"])),
                          terminal_of(str(r["last_stop_id"])), float(distance_m(r)), float(energy_j(r))))
    return Timetable(tuple(trips))
