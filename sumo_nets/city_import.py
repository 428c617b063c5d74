"""Any city: an OpenStreetMap extract and a GTFS feed in, a network folder and a starter scenario out.

    python -m sumo_nets import --osm FILE --gtfs FEED.zip [--date YYYY-MM-DD] [--routes ID,...]
                              [--out DIR] [--max-lines N] [--netconvert "OPTIONS"]

Steps (each general step lives in a module of its own):

1. netconvert the extract (:func:`sumo_nets.osm_import.import_osm`, cached by content hash);
   no OSM route relations or stop nodes are needed.
2. read the feed (:mod:`sumo_nets.gtfs`, frequencies expanded; shapes and blocks from
   :mod:`sumo_nets.gtfs_extras`), take its bus routes (``--routes``: route_id or short name)
   and the service day (``--date``, else the busiest weekday, :func:`sumo_nets.service.busiest_weekday`).
3. clip and route the trip patterns (:mod:`sumo_nets.patterns`): stops from ``stops.txt`` on
   bus lanes, the longest inside run of every trip, one SUMO route per pattern.
4. one round-trip line per route (:mod:`sumo_nets.roundtrip`) and the terminal most lines pass;
5. write the folder (:mod:`sumo_nets.network_folder`), the report
   (:mod:`sumo_nets.import_report`) and ``scenario.toml`` (:mod:`sumo_nets.starter`).
"""

from __future__ import annotations

import datetime as dt
import os
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ecp.errors import InputError
from sumo_nets.cache import cache_root
from sumo_nets.gtfs import read_gtfs
from sumo_nets.gtfs_extras import shape_points
from sumo_nets.gtfs_extras import trip_shape_block
from sumo_nets.import_plan import TERMINAL_CHOICES, plan_lines
from sumo_nets.network_folder import publish_import
from sumo_nets.osm_import import import_osm
from sumo_nets.patterns import inside_stops, route_patterns, set_shape_lengths
from sumo_nets.patterns import lonlat_to_xy
from sumo_nets.service import active_service_ids, busiest_weekday
from sumo_nets.service import is_bus_route_type

__all__ = ["DEFAULT_NETCONVERT_OPTIONS", "ImportRequest", "ImportResult", "import_city"]

#: netconvert options of every import beyond :data:`sumo_nets.osm_import.PT_OPTIONS`.
#: ``--tls.join`` merges close signals into long joined programs (cycles of 288-518 s were seen);
#: actuated programs skip the phases nobody requests, so a bus does not wait out a 5-min cycle.
DEFAULT_NETCONVERT_OPTIONS: tuple[str, ...] = ("--tls.default-type", "actuated")
#: Lines in the starter scenario at most (the busiest ones through the shared terminal).
DEFAULT_MAX_LINES = 6
#: Routes routed at most without ``--routes`` (those with the most trip stops inside the extract),
#: so a big feed on a big extract stays a starter import; ``--routes`` lifts the cap.
DEFAULT_MAX_ROUTES = 50
#: Dwell written into the SUMO routes, s (the plant sets the real dwell from passengers).
ROUTE_DWELL_S = 10.0


@dataclass(frozen=True)
class ImportRequest:
    """What to import (paths as given on the command line)."""

    osm: Path
    gtfs: Path
    out: Path
    date: dt.date | None = None
    routes: tuple[str, ...] = ()
    max_lines: int = DEFAULT_MAX_LINES
    max_routes: int = DEFAULT_MAX_ROUTES
    netconvert_options: tuple[str, ...] = ()
    cache_dir: Path | None = None
    terminals: str = "shared"  #: the scenario's lines share one terminal, or "any"

    def __post_init__(self) -> None:
        if self.terminals not in TERMINAL_CHOICES:
            raise InputError(f"--terminals: must be one of {', '.join(TERMINAL_CHOICES)}, got {self.terminals!r}")
        if self.max_lines < 1:
            raise InputError(f"--max-lines: must be >= 1, got {self.max_lines}")
        if self.max_routes < 1:
            raise InputError(f"--max-routes: must be >= 1, got {self.max_routes}")


@dataclass(frozen=True)
class ImportResult:
    """Where the import went and what it found (``report`` is import_report.json's content)."""

    folder: Path
    scenario_file: Path
    report: dict
    warnings: tuple[str, ...]


def parse_netconvert(text: str | None) -> tuple[str, ...]:
    """``--netconvert "..."`` -> option list; a user option replaces the default of the same name."""
    user = tuple(shlex.split(text)) if text else ()
    names = {o for o in user if o.startswith("--")}
    out, skip = [], False
    for i, o in enumerate(DEFAULT_NETCONVERT_OPTIONS):
        if skip:
            skip = False
            continue
        if o in names:
            skip = i + 1 < len(DEFAULT_NETCONVERT_OPTIONS) and not DEFAULT_NETCONVERT_OPTIONS[i + 1].startswith("--")
            continue
        out.append(o)
    return tuple(out) + user


def _net_name(osm: Path) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", osm.name.split(".")[0]) or "net"


def _service(feed, bus_trips: pd.DataFrame, date: dt.date | None) -> tuple[dt.date, pd.DataFrame, str]:

    if date is None:
        date, sids = busiest_weekday(feed, bus_trips["service_id"])
        how = "busiest weekday of the feed (most bus trips; earliest on ties)"
    else:
        sids = active_service_ids(feed, date)
        how = "--date"
    day = bus_trips[bus_trips["service_id"].isin(sids)]
    if day.empty:
        raise InputError(f"{feed.source}: no trip of the chosen bus routes runs on {date.isoformat()} "
                         f"({date.strftime('%A')})")
    return date, day, how


def _bus_routes(feed, wanted: tuple[str, ...]) -> pd.DataFrame:

    routes = feed.routes
    bus = routes[is_bus_route_type(routes["route_type"])]
    if bus.empty:
        raise InputError(f"{feed.source}: routes.txt has no bus route (route_type 3 or 700-799)")
    if not wanted:
        return bus
    keep = bus[bus["route_id"].isin(wanted) | bus["route_short_name"].isin(wanted)]
    known = set(bus["route_id"]) | set(bus["route_short_name"])
    missing = [w for w in wanted if w not in known]
    if missing:
        raise InputError(f"--routes: {missing[0]!r} is not a bus route of {feed.source.name} "
                         f"(route_id or route_short_name)")
    return keep


def _shape_xy(net, feed, shape_ids) -> tuple[dict[str, np.ndarray], pd.DataFrame]:

    pts = shape_points(feed, shape_ids)
    if pts.empty:
        return {}, pts

    xy = lonlat_to_xy(net, pts["lon_deg"].to_numpy(float), pts["lat_deg"].to_numpy(float))
    pts = pts.assign(x_m=xy[:, 0].round(2), y_m=xy[:, 1].round(2))
    return {sid: g[["x_m", "y_m"]].to_numpy(float) for sid, g in pts.groupby("shape_id")}, pts


def import_city(req: ImportRequest, log=print) -> ImportResult:
    """Run the whole import; see the module docstring.

    Raises
    ------
    InputError
        Missing or malformed input, netconvert failing, no bus trip on the day, or nothing
        usable (no pattern with two placed stops, no round trip): one line saying which.
    """
    import sumolib


    for what, p in (("--osm", req.osm), ("--gtfs", req.gtfs)):
        if not Path(p).is_file():
            raise InputError(f"{what}: {p}: file not found")
    warnings: list[str] = []
    options = req.netconvert_options or DEFAULT_NETCONVERT_OPTIONS
    log(f"netconvert {req.osm} ...")
    imported = import_osm(req.osm, cache_root(req.cache_dir) / "imports", name=_net_name(req.osm),
                          netconvert_options=options)
    if b"<busStop" not in imported.stops_file.read_bytes():
        warnings.append(f"{req.osm}: the OSM extract yields no bus stops of its own; stops are placed "
                        f"from the feed's stops.txt only")
    net = sumolib.net.readNet(str(imported.net_file), withInternal=True, withPrograms=True)
    log(f"reading {req.gtfs} ...")
    feed = read_gtfs(req.gtfs)
    routes = _bus_routes(feed, req.routes)
    bus_trips = feed.trips[feed.trips["route_id"].isin(set(routes["route_id"]))]
    date, day_trips, how = _service(feed, bus_trips, req.date)
    stops = inside_stops(net, feed.stops)
    if stops.empty:
        raise InputError(f"{req.gtfs}: no stop of stops.txt lies inside {req.osm.name} (is it the same city?)")
    extras = trip_shape_block(feed).set_index("trip_id")
    seq = feed.stop_sequences[feed.stop_sequences["trip_id"].isin(set(day_trips["trip_id"]))]
    log(f"routing the trip patterns of {day_trips['route_id'].nunique()} bus routes on {date.isoformat()} ...")
    pats, unclipped, skipped = route_patterns(net, seq, day_trips, stops, extras["shape_id"],
                                              None if req.routes else req.max_routes)
    if skipped:
        warnings.append(f"{len(skipped)} bus routes with fewer trip stops inside the extract are not imported "
                        f"(--max-routes {req.max_routes}; --routes picks routes): {', '.join(skipped)}")
    built = [p for p in pats if p.matched is not None]
    shape_xy, shape_pts = _shape_xy(net, feed, {p.shape_id for p in built} - {""})
    set_shape_lengths(net, pats, stops, shape_xy)
    if not built:
        raise InputError(f"nothing usable: no bus trip of {req.gtfs.name} on {date.isoformat()} has two "
                         f"consecutive stops placed on bus lanes inside {req.osm.name}")

    plan = plan_lines(net, built, day_trips, seq, req.max_lines, req.terminals)
    ctx = dict(req=req, imported=imported, net=net, feed=feed, date=date, date_how=how, stops=stops,
               patterns=pats, unclipped=unclipped, plan=plan, extras=extras, shape_pts=shape_pts,
               options=options, warnings=warnings, routes=routes, day_trips=day_trips)
    folder, report = publish_import(ctx)
    return ImportResult(folder, folder / "scenario.toml", report, tuple(warnings))


def default_out(osm: os.PathLike | str) -> Path:
    """``--out`` default: ``./<extract name>-import``."""
    return Path(f"{_net_name(Path(osm))}-import")
