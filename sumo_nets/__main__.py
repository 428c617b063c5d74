"""Command line: ``python -m sumo_nets build NAME [--cache DIR]`` and ``python -m sumo_nets list``."""

from __future__ import annotations

import argparse
import sys
import time

from ecp.errors import InputError


def _list() -> None:
    from sumo_nets.build import known_networks, network_spec

    for name in known_networks():
        spec = network_spec(name)
        print(f"{name}: {spec.description}")
        for ln in spec.lines:
            print(f"  {ln.line_id}: {ln.name} ({len(ln.stop_ids)} calls)")


def _build(name: str, cache: str | None) -> None:
    from sumo_nets.build import build_network
    from sumo_nets.lines import line_polyline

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sumo_nets", description=__doc__)
    sub = parser.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build a built-in network and its bus lines into the cache")
    b.add_argument("name")
    b.add_argument("--cache", default=None, help="cache root (default $EBUS_CACHE or ~/.cache/ebus-testbed)")
    sub.add_parser("list", help="list the built-in networks and their lines")
    args = parser.parse_args(argv)
    try:
        if args.cmd == "list":
            _list()
        else:
            _build(args.name, args.cache)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
