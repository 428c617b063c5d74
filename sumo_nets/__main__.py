"""Command line: ``python -m sumo_nets build NAME [--cache DIR]``, ``python -m sumo_nets list`` and
``python -m sumo_nets import --osm FILE --gtfs FEED.zip [--date YYYY-MM-DD] [--routes ID,...] [--out DIR]``
(see :mod:`sumo_nets.city_import`)."""

from __future__ import annotations

import argparse
import sys
import time

from ecp.errors import InputError
from sumo_nets.build import IMPORTED_NETWORKS, known_networks, network_spec
from sumo_nets.build import build_network
from sumo_nets.city_import import DEFAULT_MAX_LINES, DEFAULT_MAX_ROUTES, DEFAULT_NETCONVERT_OPTIONS
from sumo_nets.city_import import ImportRequest, default_out, import_city, parse_netconvert
from sumo_nets.import_report import summary_text
from sumo_nets.lines import line_polyline


def _list() -> None:

    for name in known_networks():
        if name in IMPORTED_NETWORKS:
            print(f"{name}: imported from an OSM extract and a GTFS feed (python -m sumo_nets build {name})")
            continue
        spec = network_spec(name)
        print(f"{name}: {spec.description}")
        for ln in spec.lines:
            print(f"  {ln.line_id}: {ln.name} ({len(ln.stop_ids)} calls)")


def _build(name: str, cache: str | None) -> None:

    t0 = time.perf_counter()
    built = build_network(name, cache)
    dt = time.perf_counter() - t0
    print(f"{built.name}: {'reused' if built.from_cache else 'built'} {built.directory} in {dt:.2f} s")
    print(f"  net    {built.net_file}\n  stops  {built.stops_file}\n  routes {built.routes_file}")
    for ln in built.lines:
        poly = line_polyline(built, ln.line_id)
        n_gaps = len(ln.stops) - 1
        print(f"  {ln.line_id}: {ln.name}: {poly.length_m / 1000:.2f} km, {len(ln.stops) - 1} stops, "
              f"mean spacing {poly.length_m / n_gaps:.0f} m")


def _import(args) -> None:
    import datetime as dt
    from pathlib import Path


    date = None
    if args.date:
        try:
            date = dt.date.fromisoformat(args.date)
        except ValueError:
            raise InputError(f"--date: expected YYYY-MM-DD, got {args.date!r}") from None
    routes = tuple(r.strip() for r in args.routes.split(",") if r.strip()) if args.routes else ()
    out = Path(args.out) if args.out else default_out(args.osm)
    t0 = time.perf_counter()
    res = import_city(ImportRequest(Path(args.osm), Path(args.gtfs), out, date, routes, args.max_lines,
                                    args.max_routes, parse_netconvert(args.netconvert),
                                    Path(args.cache) if args.cache else None, args.terminals))
    print(summary_text(res.report, res.folder))
    print(f"import took {time.perf_counter() - t0:.1f} s")


def _add_import(sub) -> None:

    i = sub.add_parser("import", help="OSM extract + GTFS feed -> network folder with a starter scenario")
    i.add_argument("--osm", required=True, help=".osm or .osm.pbf extract")
    i.add_argument("--gtfs", required=True, help="GTFS feed (zip)")
    i.add_argument("--date", help="service day YYYY-MM-DD (default: the feed's busiest weekday)")
    i.add_argument("--routes", help="comma-separated route_id or route_short_name (default: every bus route)")
    i.add_argument("--out", help="network folder to write (default ./<extract>-import)")
    i.add_argument("--max-lines", type=int, default=DEFAULT_MAX_LINES,
                   help=f"lines in the starter scenario at most (default {DEFAULT_MAX_LINES})")
    i.add_argument("--max-routes", type=int, default=DEFAULT_MAX_ROUTES,
                   help=f"without --routes: import at most this many routes, those with the most trip stops "
                        f"inside the extract (default {DEFAULT_MAX_ROUTES})")
    i.add_argument("--netconvert", metavar='"OPTIONS"',
                   help="extra netconvert options in one quoted string; one named like a default replaces it "
                        f"(defaults: {' '.join(DEFAULT_NETCONVERT_OPTIONS)})")
    i.add_argument("--terminals", default="shared", choices=("shared", "any"),
                   help="shared: the starter scenario's lines all turn at the stop most lines pass; any: the "
                        "busiest lines wherever they turn, the depot at that stop, deadheads between terminals "
                        "(default shared)")
    i.add_argument("--cache", default=None, help="netconvert cache root (default $EBUS_CACHE or ~/.cache/ebus-testbed)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sumo_nets", description=__doc__)
    sub = parser.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build a built-in network and its bus lines into the cache")
    b.add_argument("name")
    b.add_argument("--cache", default=None, help="cache root (default $EBUS_CACHE or ~/.cache/ebus-testbed)")
    sub.add_parser("list", help="list the built-in networks and their lines")
    _add_import(sub)
    args = parser.parse_args(argv)
    try:
        if args.cmd == "list":
            _list()
        elif args.cmd == "import":
            _import(args)
        else:
            _build(args.name, args.cache)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
