"""A GTFS bus timetable clipped to an OSM extract, as SUMO vehicles (any city).

One job: where a feed covers a whole region and the extract only a part of it, run the part of
every bus trip that lies inside. Steps:

1. the extract is imported with :func:`sumo_nets.osm_import.import_osm` (cached);
2. the feed's stops inside the net's boundary are matched to bus lanes
   (:func:`sumo_nets.matching.match_relation`: nearby bus lanes as candidates, a Viterbi over
   shortest bus paths); every stop left out is reported with its reason;
3. every bus trip (route_type 3 or 700-799) of the chosen service day is clipped to its
   longest run of consecutive matchable inside stops (at least two), and the run is routed on
   the net (a run whose stop cannot be routed is shrunk to its longest routable stretch);
4. the clipped trips of a service window are written as SUMO vehicles (depart = GTFS arrival
   at the first inside stop; each stop ``until`` the GTFS departure, with ``duration`` = GTFS
   dwell or the spec's ``default_dwell_s`` when the feed gives none) plus a ``busStop``
   additional file.

The service day is the busiest weekday (most bus trips) among the dates the feed's
``calendar``/``calendar_dates`` make active (:func:`sumo_nets.service.busiest_weekday`);
ties go to the earliest. A city names its files and defaults in a :class:`GtfsVehiclesSpec`.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pandas as pd

from ecp.errors import InputError
from sumo_nets.cache import cache_root
from sumo_nets.gtfs import GtfsFeed, read_gtfs
from sumo_nets.matching import OsmStop, PtRelation, _candidates, match_relation
from sumo_nets.osm_import import ImportedNetwork, import_osm
from sumo_nets.service import active_service_ids, busiest_weekday, is_bus_route_type, longest_runs

__all__ = ["GtfsTimetable", "GtfsVehiclesSpec", "build_gtfs_vehicles", "parse_window"]


@dataclass(frozen=True)
class GtfsVehiclesSpec:
    """A city's names and defaults for :func:`build_gtfs_vehicles`.

    ``name`` is the net's cache name (``"helsinki"``); ``tag`` names the outputs: the folder
    ``<name>-<tag>-<key>/``, the files ``<name>.<tag>.rou.xml`` and
    ``<name>.<tag>.busstops.add.xml``, busStop ids ``<tag><GTFS stop_id>`` and the vType
    ``<tag>_bus``. ``version`` and the bytes of ``code_files`` (the city's module) are part of
    the cache key besides this module's own code; ``feed_label`` names the feed in messages.
    """

    name: str
    tag: str
    default_dwell_s: float
    netconvert_options: tuple[str, ...]
    version: bytes
    code_files: tuple[Path, ...] = ()
    feed_label: str = "GTFS feed"


@dataclass(frozen=True)
class GtfsTimetable:
    """A GTFS timetable clipped to an OSM extract.

    Attributes
    ----------
    network : ImportedNetwork
        netconvert's outputs for the extract.
    service_date : datetime.date
    window_start_s, window_end_s : float
        Service window written to ``routes_file`` (seconds after midnight,
        trips whose first inside stop is in ``[start, end)``).
    routes_file : Path
        SUMO routes: one ``vType`` and one vehicle per clipped trip in the window.
    busstops_file : Path
        ``busStop`` additional file (every stop any clipped trip of the day serves).
    stops : pandas.DataFrame
        Every feed stop inside the extract: stop_id, stop_name, stop_lon_deg,
        stop_lat_deg, x_m, y_m, matched, busstop_ids, reason (why unmatched).
    trips : pandas.DataFrame
        Every clipped bus trip of the service day: trip_id, vehicle_id,
        route_id, route_short_name, depart_s, last_departure_s, n_stops,
        busstop_ids, gtfs_stop_ids, edges (space-separated), length_m, in_window.
    stop_calls : pandas.DataFrame
        One row per (trip_id, call): trip_id, vehicle_id, call, busstop_id,
        gtfs_stop_id, arrival_s, departure_s, until_s, duration_s.
    unmatched : pandas.DataFrame
        Per routing pattern, stops a routed run left out: gtfs_stop_ids of the
        pattern, stop_id, reason, n_trips.
    """

    network: ImportedNetwork
    service_date: dt.date
    window_start_s: float
    window_end_s: float
    routes_file: Path
    busstops_file: Path
    stops: pd.DataFrame = field(repr=False, compare=False)
    trips: pd.DataFrame = field(repr=False, compare=False)
    stop_calls: pd.DataFrame = field(repr=False, compare=False)
    unmatched: pd.DataFrame = field(repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (0.0 <= self.window_start_s < self.window_end_s):
            raise InputError(f"GtfsTimetable.window: need 0 <= start < end, got "
                             f"{self.window_start_s}..{self.window_end_s}")

    def summary(self) -> dict:
        """Counts for reports (stops inside, matched, routes, clipped trips, in window)."""
        win = self.trips[self.trips["in_window"]]
        hours = (self.window_end_s - self.window_start_s) / 3600.0
        return {
            "service_date": self.service_date.isoformat(),
            "stops_inside": int(len(self.stops)),
            "stops_matched": int(self.stops["matched"].sum()),
            "bus_routes": int(self.trips["route_id"].nunique()),
            "clipped_trips_day": int(len(self.trips)),
            "clipped_trips_window": int(len(win)),
            "clipped_trips_per_hour_window": round(len(win) / hours, 2),
            "routes_in_window": int(win["route_id"].nunique()),
        }


def _vehicle_id(trip_id: str) -> str:
    # sumo ids may not hold blanks, '|', ';' or ','.
    return re.sub(r"[^A-Za-z0-9_.:#+-]", "_", trip_id)


def _key(spec: GtfsVehiclesSpec, paths: list[Path], extra: str) -> str:
    here = Path(__file__).parent
    h = hashlib.sha256(spec.version)
    for p in [*paths, *spec.code_files, Path(__file__), here / "matching.py", here / "service.py", here / "gtfs.py"]:
        h.update(hashlib.sha256(p.read_bytes()).digest())
    h.update(extra.encode())
    return h.hexdigest()[:16]


def parse_window(window: tuple[float, float], where: str) -> tuple[float, float]:
    """``(start_s, end_s)`` as floats with ``0 <= start < end`` (``where`` names the caller in the error)."""
    try:
        a, b = float(window[0]), float(window[1])
    except (TypeError, ValueError, IndexError):
        raise InputError(f"{where}: window must be (start_s, end_s), got {window!r}") from None
    if not (np.isfinite(a) and np.isfinite(b) and 0.0 <= a < b):
        raise InputError(f"{where}: window must satisfy 0 <= start_s < end_s, got {window!r}")
    return a, b


def build_gtfs_vehicles(
    spec: GtfsVehiclesSpec,
    pbf: Path,
    feed_zip: Path,
    out_dir: os.PathLike | str | None = None,
    *,
    window_s: tuple[float, float],
    service_date: dt.date | None = None,
) -> GtfsTimetable:
    """Clip the bus timetable of ``feed_zip`` to the extract ``pbf`` and write SUMO inputs.

    Parameters
    ----------
    spec : GtfsVehiclesSpec
        The city's names and defaults.
    pbf, feed_zip : Path
        The OSM extract and the GTFS feed (both must exist).
    out_dir : path, optional
        Cache root; the net goes to ``out_dir/<name>-<hash>/`` (see :func:`import_osm`), the
        timetable files to ``out_dir/<name>-<tag>-<key>/``. Default: ``<cache root>/imports``
        (:func:`sumo_nets.cache.cache_root`).
    window_s : (float, float)
        Service window ``[start, end)`` in seconds after midnight for the routes file.
    service_date : datetime.date, optional
        Service day; default the busiest weekday (:func:`busiest_weekday`).

    Raises
    ------
    InputError
        A bad window, a date with no bus service, or no clipped trip at all.
    """
    start_s, end_s = parse_window(window_s, "build_gtfs_vehicles")
    if out_dir is None:
        out_dir = cache_root() / "imports"
    network = import_osm(pbf, out_dir, name=spec.name, netconvert_options=spec.netconvert_options)

    import sumolib

    net = sumolib.net.readNet(str(network.net_file))
    feed = read_gtfs(feed_zip)
    stops = _inside_stops(net, feed)

    bus_routes = feed.routes.loc[is_bus_route_type(feed.routes["route_type"]), "route_id"]
    bus_trips = feed.trips[feed.trips["route_id"].isin(set(bus_routes))]
    if service_date is None:
        service_date, sids = busiest_weekday(feed, bus_trips["service_id"])
    else:
        sids = active_service_ids(feed, service_date)
    day_trips = bus_trips[bus_trips["service_id"].isin(sids)]
    if day_trips.empty:
        raise InputError(f"{feed_zip}: no bus trip runs on {service_date.isoformat()}")

    key = _key(spec, [feed_zip, network.net_file], f"{service_date.isoformat()}|{start_s!r}|{end_s!r}")
    entry = Path(out_dir) / f"{spec.name}-{spec.tag}-{key}"
    entry.mkdir(parents=True, exist_ok=True)

    seq = feed.stop_sequences[feed.stop_sequences["trip_id"].isin(set(day_trips["trip_id"]))]
    seq = seq.reset_index(drop=True)
    matchable = set(stops.loc[stops["matched"], "stop_id"])
    runs = longest_runs(seq, seq["stop_id"].isin(matchable).to_numpy())
    runs = runs[runs["n_stops"] >= 2]
    trips, calls, unmatched, stops = _route_runs(net, seq, runs, day_trips, stops, spec)
    if trips.empty:
        raise InputError(f"{feed_zip}: no bus trip has two consecutive matched stops inside {pbf.name}")
    trips["in_window"] = (trips["depart_s"] >= start_s) & (trips["depart_s"] < end_s)

    routes_file = entry / f"{spec.name}.{spec.tag}.rou.xml"
    busstops_file = entry / f"{spec.name}.{spec.tag}.busstops.add.xml"
    _write_busstops(busstops_file, calls, trips, stops)
    _write_routes(routes_file, trips[trips["in_window"]], calls, f"{spec.tag}_bus")
    stops.to_csv(entry / "stops.csv", index=False)
    trips.to_csv(entry / "trips.csv", index=False)
    calls.to_csv(entry / "stop_calls.csv", index=False)
    unmatched.to_csv(entry / "unmatched.csv", index=False)
    return GtfsTimetable(network, service_date, start_s, end_s, routes_file, busstops_file,
                         stops, trips, calls, unmatched)


# ------------------------------------------------------------------ steps
def _inside_stops(net, feed: GtfsFeed) -> pd.DataFrame:
    """Feed stops inside the net boundary, with whether a bus lane is near (reason if not)."""
    s = feed.stops
    xy = np.array([net.convertLonLat2XY(lon, lat) for lon, lat in
                   zip(s["stop_lon_deg"], s["stop_lat_deg"])], dtype=float).reshape(-1, 2)
    xmin, ymin, xmax, ymax = net.getBoundary()
    inside = (xy[:, 0] >= xmin) & (xy[:, 0] <= xmax) & (xy[:, 1] >= ymin) & (xy[:, 1] <= ymax)
    out = s.loc[inside, ["stop_id", "stop_name", "stop_lon_deg", "stop_lat_deg"]].copy()
    out["x_m"], out["y_m"] = xy[inside, 0].round(2), xy[inside, 1].round(2)
    matched, reasons = [], []
    for i, r in enumerate(out.itertuples(index=False)):
        has = bool(_candidates(net, OsmStop(i, r.stop_lon_deg, r.stop_lat_deg, r.stop_name)))
        matched.append(has)
        reasons.append("" if has else "no bus lane within 100 m")
    out["matched"] = matched
    out["reason"] = reasons
    out["busstop_ids"] = ""
    return out.sort_values("stop_id", ignore_index=True)


def _route_runs(net, seq, runs, day_trips, stops, spec: GtfsVehiclesSpec):
    """Route each distinct run pattern once; shrink a run where a stop cannot be routed."""
    stop_info = stops.set_index("stop_id")
    ids = seq["stop_id"].to_numpy()
    patterns: dict[tuple[str, ...], list[tuple[str, int]]] = {}
    for trip_id, first, n in runs.itertuples(index=False):
        patterns.setdefault(tuple(ids[first:first + n]), []).append((trip_id, first))

    routed: dict[tuple[str, ...], tuple[int, object]] = {}  # pattern -> (offset in run, MatchedLine)
    unmatched_rows = []
    for pat in sorted(patterns):
        offset, sub = 0, pat
        while len(sub) >= 2:
            rel = PtRelation(0, "", "", spec.tag, False, tuple(
                OsmStop(i, float(stop_info.at[sid, "stop_lon_deg"]), float(stop_info.at[sid, "stop_lat_deg"]),
                        str(stop_info.at[sid, "stop_name"])) for i, sid in enumerate(sub)))
            ml = match_relation(net, rel)
            if not ml.unmatched and len(ml.stops) == len(sub):
                routed[pat] = (offset, ml)
                break
            bad = sorted({u[0] for u in ml.unmatched})
            for b in bad:
                unmatched_rows.append({"pattern": " ".join(pat), "stop_id": sub[b],
                                       "reason": next(u[2] for u in ml.unmatched if u[0] == b),
                                       "n_trips": len(patterns[pat])})
            # Keep the longest stretch between left-out stops and route it again.
            cuts = [-1, *bad, len(sub)]
            a, b = max(((cuts[k] + 1, cuts[k + 1]) for k in range(len(cuts) - 1)),
                       key=lambda ab: (ab[1] - ab[0], -ab[0]))
            offset, sub = offset + a, sub[a:b]

    # busStop ids: one per (GTFS stop, lane); suffix only where a stop got several lanes.
    lanes: dict[str, set[str]] = {}
    for pat, (off, ml) in routed.items():
        for k, ms in enumerate(ml.stops):
            lanes.setdefault(pat[off + k], set()).add(ms.lane)
    bs_id = {}
    placed = {}
    for sid, ls in lanes.items():
        for i, lane in enumerate(sorted(ls)):
            bs_id[(sid, lane)] = f"{spec.tag}{sid}" if len(ls) == 1 else f"{spec.tag}{sid}_{i}"
    routes = day_trips.set_index("trip_id")
    arr = seq["arrival_time_s"].to_numpy()
    dep = seq["departure_time_s"].to_numpy()
    trip_rows, call_rows = [], []
    for pat in sorted(routed):
        off, ml = routed[pat]
        stop_bs = []
        for k, ms in enumerate(ml.stops):
            b = bs_id[(pat[off + k], ms.lane)]
            placed[b] = ms
            stop_bs.append(b)
        for trip_id, first in patterns[pat]:
            r0 = first + off
            n = len(ml.stops)
            vid = _vehicle_id(trip_id)
            a_s, d_s = arr[r0:r0 + n], dep[r0:r0 + n]
            dwell = np.where(d_s - a_s > 0, d_s - a_s, spec.default_dwell_s)
            trip_rows.append({
                "trip_id": trip_id, "vehicle_id": vid, "route_id": routes.at[trip_id, "route_id"],
                "route_short_name": routes.at[trip_id, "route_short_name"],
                "depart_s": float(a_s[0]), "last_departure_s": float(d_s[-1]), "n_stops": n,
                "busstop_ids": " ".join(stop_bs), "gtfs_stop_ids": " ".join(pat[off:off + n]),
                "edges": " ".join(ml.edges), "length_m": ml.length_m,
            })
            for k in range(n):
                call_rows.append({"trip_id": trip_id, "vehicle_id": vid, "call": k, "busstop_id": stop_bs[k],
                                  "gtfs_stop_id": pat[off + k], "arrival_s": float(a_s[k]),
                                  "departure_s": float(d_s[k]), "until_s": float(d_s[k]),
                                  "duration_s": float(dwell[k])})
    trips = pd.DataFrame(trip_rows, columns=[
        "trip_id", "vehicle_id", "route_id", "route_short_name", "depart_s", "last_departure_s", "n_stops",
        "busstop_ids", "gtfs_stop_ids", "edges", "length_m"])
    if trips["vehicle_id"].duplicated().any():
        dup = trips.loc[trips["vehicle_id"].duplicated(), "trip_id"].iloc[0]
        raise InputError(f"{spec.feed_label}: trip_id {dup!r} collides with another after making it a sumo id")
    trips = trips.sort_values(["depart_s", "vehicle_id"], ignore_index=True)
    calls = pd.DataFrame(call_rows, columns=[
        "trip_id", "vehicle_id", "call", "busstop_id", "gtfs_stop_id", "arrival_s", "departure_s",
        "until_s", "duration_s"]).sort_values(["vehicle_id", "call"], ignore_index=True)
    stops = stops.copy()
    by_stop: dict[str, list[str]] = {}
    for (sid, _), b in bs_id.items():
        by_stop.setdefault(sid, []).append(b)
    stops["busstop_ids"] = stops["stop_id"].map(lambda s: " ".join(sorted(by_stop.get(s, []))))
    stops.attrs["placed"] = placed
    unmatched = pd.DataFrame(unmatched_rows, columns=["pattern", "stop_id", "reason", "n_trips"])
    return trips, calls, unmatched, stops


def _write_busstops(path: Path, calls: pd.DataFrame, trips: pd.DataFrame, stops: pd.DataFrame) -> None:
    placed = stops.attrs["placed"]
    names = stops.set_index("stop_id")["stop_name"]
    lines = calls.merge(trips[["trip_id", "route_short_name"]], on="trip_id").groupby("busstop_id")[
        "route_short_name"].agg(lambda s: " ".join(sorted(set(s))))
    gtfs_of = calls.drop_duplicates("busstop_id").set_index("busstop_id")["gtfs_stop_id"]
    rows = ['<?xml version="1.0" encoding="UTF-8"?>', "<additional>"]
    for b in sorted(placed):
        s = placed[b]
        name = str(names.get(gtfs_of[b], ""))
        name_attr = f" name={quoteattr(name)}" if name else ""  # sumo rejects name=""
        rows.append(f'    <busStop id={quoteattr(b)}{name_attr} lane={quoteattr(s.lane)} '
                    f'startPos="{s.start_pos_m:.2f}" endPos="{s.end_pos_m:.2f}" friendlyPos="true" '
                    f'lines={quoteattr(lines[b])}/>')
    rows.append("</additional>")
    tmp = path.with_suffix(".tmp")
    tmp.write_text("\n".join(rows) + "\n", encoding="utf-8")
    tmp.replace(path)


def _write_routes(path: Path, trips: pd.DataFrame, calls: pd.DataFrame, vtype: str) -> None:
    by_vid = {v: g for v, g in calls.groupby("vehicle_id", sort=False)}
    rows = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>",
            f'    <vType id="{vtype}" vClass="bus" length="12.00" minGap="2.50" maxSpeed="22.22" '
            f'accel="1.2" decel="4.0" personCapacity="80"/>']
    for t in trips.sort_values(["depart_s", "vehicle_id"]).itertuples(index=False):
        rows.append(f'    <vehicle id={quoteattr(t.vehicle_id)} type="{vtype}" depart="{t.depart_s:.2f}" '
                    f'departPos="0" line={quoteattr(str(t.route_short_name))}>')
        rows.append(f'        <param key="gtfs.trip_id" value={quoteattr(t.trip_id)}/>')
        rows.append(f'        <route edges={quoteattr(t.edges)}/>')
        for c in by_vid[t.vehicle_id].itertuples(index=False):
            rows.append(f'        <stop busStop={quoteattr(c.busstop_id)} until="{c.until_s:.2f}" '
                        f'duration="{c.duration_s:.2f}"/>')
        rows.append("    </vehicle>")
    rows.append("</routes>")
    tmp = path.with_suffix(".tmp")
    tmp.write_text("\n".join(rows) + "\n", encoding="utf-8")
    tmp.replace(path)
