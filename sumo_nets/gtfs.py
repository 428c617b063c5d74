"""Read a GTFS feed (zip) into tidy tables, with ``frequencies.txt`` expanded.

SUMO's ``gtfs2pt.py`` ignores ``frequencies.txt``; feeds like HSL's define
most trips only as a template trip plus headway windows. Here every window is
expanded into concrete trips: for a row ``(trip_id, start_time, end_time,
headway_secs)`` trips depart at ``start_time + k * headway_secs`` for all
``k >= 0`` with a departure strictly before ``end_time`` (GTFS reference), and
each one keeps the template's stop-to-stop offsets. A template trip that has
frequency rows is replaced by its expansions.

Expanded trip ids are ``<template trip_id>#<departure_time_s>``.
"""

from __future__ import annotations

import io
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ecp.errors import InputError

__all__ = ["GtfsFeed", "REQUIRED", "parse_gtfs_time_s", "read_gtfs"]

#: Required files and their required fields.
REQUIRED: dict[str, tuple[str, ...]] = {
    "stops.txt": ("stop_id", "stop_lat", "stop_lon"),
    "routes.txt": ("route_id", "route_type"),
    "trips.txt": ("route_id", "service_id", "trip_id"),
    "stop_times.txt": ("trip_id", "stop_id", "stop_sequence", "arrival_time", "departure_time"),
}
_OPTIONAL: dict[str, tuple[str, ...]] = {
    "calendar.txt": ("service_id", "monday", "tuesday", "wednesday", "thursday", "friday",
                     "saturday", "sunday", "start_date", "end_date"),
    "calendar_dates.txt": ("service_id", "date", "exception_type"),
    "frequencies.txt": ("trip_id", "start_time", "end_time", "headway_secs"),
}


def parse_gtfs_time_s(values: pd.Series, *, where: str) -> np.ndarray:
    """``H:MM:SS`` / ``HH:MM:SS`` (hours may exceed 23) -> seconds after midnight.

    Empty cells become NaN (GTFS allows untimed intermediate stops).

    Raises
    ------
    InputError
        A non-empty cell that is not a valid time; ``where`` names file and field.
    """
    codes, uniq = pd.factorize(values.fillna("").astype(str), sort=False)
    s = pd.Series(uniq, dtype=object).str.strip()  # a feed repeats few distinct times: parse each once
    parts = s.str.extract(r"^(\d+):([0-5]\d):([0-5]\d)$")
    bad = (s != "") & parts[0].isna()
    if bad.any():
        first = s[bad].iloc[0]
        raise InputError(f"{where}: invalid GTFS time {first!r} (expected HH:MM:SS)")
    num = parts.astype(float)
    per_value = (num[0] * 3600.0 + num[1] * 60.0 + num[2]).to_numpy()
    return per_value[codes] if len(codes) else np.zeros(0)


@dataclass(frozen=True)
class GtfsFeed:
    """Tables of a GTFS feed; times in seconds after midnight of the service day.

    Attributes
    ----------
    source : Path
    routes, stops, calendar, calendar_dates, frequencies : pandas.DataFrame
        The feed's files (strings; empty frames if an optional file is absent).
    trips : pandas.DataFrame
        Tidy concrete trips, one row each: trip_id, template_trip_id,
        from_frequency, route_id, route_short_name, direction_id, service_id,
        departure_time_s, arrival_time_s, first_stop_id, last_stop_id, n_stops.
    stop_sequences : pandas.DataFrame
        One row per (trip_id, stop_sequence): stop_id, stop_name, stop_lon_deg,
        stop_lat_deg, arrival_time_s, departure_time_s - for concrete trips.
    """

    source: Path
    routes: pd.DataFrame = field(repr=False)
    stops: pd.DataFrame = field(repr=False)
    calendar: pd.DataFrame = field(repr=False)
    calendar_dates: pd.DataFrame = field(repr=False)
    frequencies: pd.DataFrame = field(repr=False)
    trips: pd.DataFrame = field(repr=False)
    stop_sequences: pd.DataFrame = field(repr=False)


def _read(z: zipfile.ZipFile, src: Path, name: str, fields: tuple[str, ...],
          required: bool) -> pd.DataFrame:
    members = {Path(n).name: n for n in z.namelist()}
    if name not in members:
        if required:
            raise InputError(f"{src}: GTFS feed lacks required file {name}")
        return pd.DataFrame({f: pd.Series(dtype=str) for f in fields})
    try:
        raw = z.read(members[name]).decode("utf-8-sig")
        df = pd.read_csv(io.StringIO(raw), dtype=str, keep_default_na=False)
    except (UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{src}: {name}: cannot parse CSV: {str(exc).splitlines()[0]}") from None
    df.columns = [c.strip() for c in df.columns]
    for f in fields:
        if f not in df.columns:
            raise InputError(f"{src}: {name} lacks required field {f}")
    return df


def _float_col(df: pd.DataFrame, col: str, where: str) -> np.ndarray:
    vals = pd.to_numeric(df[col].str.strip(), errors="coerce")
    if vals.isna().any():
        bad = df.loc[vals.isna(), col].iloc[0]
        raise InputError(f"{where}: field {col} has non-numeric value {bad!r}")
    return vals.to_numpy(dtype=float)


def _expand_frequencies(st: pd.DataFrame, freq: pd.DataFrame, src: Path) -> pd.DataFrame:
    """Concrete stop times: templates with frequency rows replaced by expansions."""
    st = st.copy()
    st["template_trip_id"] = st["trip_id"]
    st["from_frequency"] = False
    if freq.empty:
        return st
    where = f"{src}: frequencies.txt"
    start_s = parse_gtfs_time_s(freq["start_time"], where=f"{where} start_time")
    end_s = parse_gtfs_time_s(freq["end_time"], where=f"{where} end_time")
    headway_s = _float_col(freq, "headway_secs", where)
    if np.isnan(start_s).any() or np.isnan(end_s).any():
        raise InputError(f"{where}: empty start_time or end_time")
    if (headway_s <= 0).any():
        raise InputError(f"{where}: headway_secs must be > 0")
    unknown = set(freq["trip_id"]) - set(st["trip_id"])
    if unknown:
        raise InputError(f"{where}: trip_id {sorted(unknown)[0]!r} has no stop_times")
    # Number of departures per window: start + k*h < end.
    counts = np.maximum(0, np.ceil((end_s - start_s) / headway_s)).astype(int)
    win = np.repeat(np.arange(len(freq)), counts)
    k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    deps = pd.DataFrame({
        "template_trip_id": freq["trip_id"].to_numpy()[win],
        "dep_s": start_s[win] + k * headway_s[win],
    }).drop_duplicates()
    tmpl = st[st["trip_id"].isin(set(freq["trip_id"]))].copy()
    t0 = tmpl.groupby("trip_id")["departure_time_s"].transform("min")
    tmpl["offset_arr_s"] = tmpl["arrival_time_s"] - t0
    tmpl["offset_dep_s"] = tmpl["departure_time_s"] - t0
    exp = deps.merge(tmpl.drop(columns=["template_trip_id"]).rename(
        columns={"trip_id": "template_trip_id"}), on="template_trip_id")
    exp["arrival_time_s"] = exp["dep_s"] + exp["offset_arr_s"]
    exp["departure_time_s"] = exp["dep_s"] + exp["offset_dep_s"]
    exp["trip_id"] = exp["template_trip_id"] + "#" + exp["dep_s"].round().astype(int).astype(str)
    exp["from_frequency"] = True
    exp = exp.drop(columns=["dep_s", "offset_arr_s", "offset_dep_s"])
    plain = st[~st["trip_id"].isin(set(freq["trip_id"]))]
    return pd.concat([plain, exp[plain.columns]], ignore_index=True)


def read_gtfs(zip_path: os.PathLike | str) -> GtfsFeed:
    """Read a GTFS zip into tidy tables (no download, pandas + zipfile).

    Parameters
    ----------
    zip_path : path
        GTFS feed as a zip (files at the top level or in one folder).

    Returns
    -------
    GtfsFeed

    Raises
    ------
    InputError
        Missing file or zip, a required file or field absent, unparseable
        times or coordinates, or trips/stop_times referring to unknown ids.
    """
    src = Path(zip_path)
    t, o = _read_tables(src)
    stops = _stops_table(t["stops.txt"], src)
    routes = t["routes.txt"]
    if "route_short_name" not in routes.columns:
        routes["route_short_name"] = ""
    st = _stop_times_table(t["stop_times.txt"], src)
    _check_references(src, st, stops, t["trips.txt"], routes)
    st = st.sort_values(["trip_id", "stop_sequence"], kind="stable")
    st = _expand_frequencies(st, o["frequencies.txt"], src)
    st = st.sort_values(["trip_id", "stop_sequence"], kind="stable", ignore_index=True)
    st = st.merge(stops[["stop_id", "stop_name", "stop_lon_deg", "stop_lat_deg"]],
                  on="stop_id", how="left")
    trips = _trips_table(st, t["trips.txt"], routes)
    seq = st[["trip_id", "stop_sequence", "stop_id", "stop_name", "stop_lon_deg",
              "stop_lat_deg", "arrival_time_s", "departure_time_s"]]
    return GtfsFeed(
        source=src, routes=routes, stops=stops, calendar=o["calendar.txt"],
        calendar_dates=o["calendar_dates.txt"], frequencies=o["frequencies.txt"],
        trips=trips, stop_sequences=seq,
    )


def _read_tables(src: Path) -> tuple[dict, dict]:
    """(required tables, optional tables) of the zip, by file name."""
    if not src.is_file():
        raise InputError(f"{src}: file not found")
    try:
        z = zipfile.ZipFile(src)
    except zipfile.BadZipFile:
        raise InputError(f"{src}: not a zip file (a GTFS feed is a zip)") from None
    with z:
        t = {n: _read(z, src, n, f, True) for n, f in REQUIRED.items()}
        o = {n: _read(z, src, n, f, False) for n, f in _OPTIONAL.items()}
    if o["calendar.txt"].empty and o["calendar_dates.txt"].empty:  # no day has any service
        raise InputError(f"{src}: neither calendar.txt nor calendar_dates.txt (GTFS needs one of them)")
    return t, o


def _stops_table(stops: pd.DataFrame, src: Path) -> pd.DataFrame:
    lon = _float_col(stops, "stop_lon", f"{src}: stops.txt")
    lat = _float_col(stops, "stop_lat", f"{src}: stops.txt")
    if (np.abs(lon) > 180).any() or (np.abs(lat) > 90).any():
        raise InputError(f"{src}: stops.txt: stop_lon/stop_lat out of range")
    stops = stops.assign(stop_lon_deg=lon, stop_lat_deg=lat)
    if "stop_name" not in stops.columns:
        stops["stop_name"] = ""
    return stops


def _stop_times_table(st: pd.DataFrame, src: Path) -> pd.DataFrame:
    where = f"{src}: stop_times.txt"
    st = pd.DataFrame({
        "trip_id": st["trip_id"],
        "stop_id": st["stop_id"],
        "stop_sequence": _float_col(st, "stop_sequence", where).astype(int),
        "arrival_time_s": parse_gtfs_time_s(st["arrival_time"], where=f"{where} arrival_time"),
        "departure_time_s": parse_gtfs_time_s(st["departure_time"], where=f"{where} departure_time"),
    })
    # GTFS: either time may be given alone at a timepoint.
    st["arrival_time_s"] = st["arrival_time_s"].fillna(st["departure_time_s"])
    st["departure_time_s"] = st["departure_time_s"].fillna(st["arrival_time_s"])
    return st


def _check_references(src: Path, st: pd.DataFrame, stops: pd.DataFrame, trips_raw: pd.DataFrame,
                      routes: pd.DataFrame) -> None:
    """Every stop_id, trip_id and route_id referred to exists."""
    where = f"{src}: stop_times.txt"
    unknown_stop = ~st["stop_id"].isin(set(stops["stop_id"]))
    if unknown_stop.any():
        raise InputError(f"{where}: stop_id {st.loc[unknown_stop, 'stop_id'].iloc[0]!r} not in stops.txt")
    unknown_trip = ~st["trip_id"].isin(set(trips_raw["trip_id"]))
    if unknown_trip.any():
        raise InputError(f"{where}: trip_id {st.loc[unknown_trip, 'trip_id'].iloc[0]!r} not in trips.txt")
    unknown_route = ~trips_raw["route_id"].isin(set(routes["route_id"]))
    if unknown_route.any():
        raise InputError(f"{src}: trips.txt: route_id {trips_raw.loc[unknown_route, 'route_id'].iloc[0]!r} "
                         "not in routes.txt")


def _trips_table(st: pd.DataFrame, trips_raw: pd.DataFrame, routes: pd.DataFrame) -> pd.DataFrame:
    """One row per (expanded) trip: times, end stops, route and direction."""
    g = st.groupby("trip_id", sort=True)
    per_trip = pd.DataFrame({
        "template_trip_id": g["template_trip_id"].first(),
        "from_frequency": g["from_frequency"].first(),
        "departure_time_s": g["departure_time_s"].first(),
        "arrival_time_s": g["arrival_time_s"].last(),
        "first_stop_id": g["stop_id"].first(),
        "last_stop_id": g["stop_id"].last(),
        "n_stops": g.size(),
    }).reset_index()
    tr = trips_raw.copy()
    if "direction_id" not in tr.columns:
        tr["direction_id"] = ""
    trips = per_trip.merge(
        tr[["trip_id", "route_id", "direction_id", "service_id"]].rename(
            columns={"trip_id": "template_trip_id"}),
        on="template_trip_id", how="left",
    ).merge(routes[["route_id", "route_short_name"]], on="route_id", how="left")
    trips["direction_id"] = pd.to_numeric(trips["direction_id"], errors="coerce").astype("Int64")
    return trips[[
        "trip_id", "template_trip_id", "from_frequency", "route_id", "route_short_name",
        "direction_id", "service_id", "departure_time_s", "arrival_time_s",
        "first_stop_id", "last_stop_id", "n_stops",
    ]].sort_values(["route_id", "direction_id", "departure_time_s", "trip_id"],
                   ignore_index=True)
