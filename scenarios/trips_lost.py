"""Which trips a policy loses: per trip, on how many seeds it was cancelled or its bus stranded on
it, and on how many it left more than 3 min late, per policy and fleet, from sweep directories.

    python -m scenarios.trips_lost DIR [DIR ...] [--fleet N ...] [--out FILE.csv]

Each ``DIR`` is a sweep's run directory (``<out>/<sweep name>``, with ``runs/``), as
:mod:`scenarios.sweep` and :mod:`scenarios.fleet_search` write them. A run is named by its
``sweep`` (the sweep file's name, kept in the run) and the search's policy of each of its modes
(:func:`scenarios.fleet_search.policy_of`: the mode, the dynamic one without predictions set
apart), and the grid axes of the run other than ``traffic``
and ``fleet.buses`` name a ``variant`` beside it (for example
``dynamic.on_trip_predictions=arrival``), so that one directory of ablations reads as several
policies. ``--fleet`` keeps only those values of ``fleet.buses`` (spares not counted, as in the
run ids). The table (tidy, one row per traffic level, sweep, policy, variant, fleet and trip): ``seeds``
(days run at that fleet), ``seeds_lost`` (the trip cancelled or its bus stranded on it),
``seeds_late_3min`` (served, departed more than 3 min late), the trip's line and planned
departure. Printed as one column per sweep, policy and fleet, trips that no policy lost or made late
left out.

Exit status: 0 done, 2 bad input (one line on stderr), 1 a bug.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from ecp.errors import InputError
from scenarios.cli import EXIT_OK, HelpFormatter, run_cli
from scenarios.fleet_search import policy_of
from scenarios.outputs import atomic_write
from scenarios.sweep import trusted_runs

__all__ = ["trip_outcomes", "lost_table", "main"]

LATE_S = 180.0
_AXES_NOT_VARIANT = ("traffic", "fleet.buses")
COLUMNS = ("traffic", "sweep", "policy", "variant", "fleet_buses", "trip_id", "line_id", "planned_departure_s",
           "seeds", "seeds_lost", "seeds_late_3min")


def trip_outcomes(directory: Path) -> pd.DataFrame:
    """Every trip row of a sweep directory's finished runs, with ``sweep``, ``policy``, ``variant``,
    ``fleet_buses`` and ``traffic`` of its run; run files that cannot be trusted are refused."""
    frames = []
    for _, rec, trips in trusted_runs(directory):
        point = {k: v for k, v in rec["point"]}
        variant = ", ".join(f"{k}={v}" for k, v in point.items() if k not in _AXES_NOT_VARIANT)
        for mode, t in trips.groupby("mode"):
            frames.append(t.assign(sweep=str(rec["sweep"]), policy=policy_of(mode, rec["scenario"]), variant=variant,
                                   fleet_buses=int(rec["scenario"]["fleet"]["buses"]),
                                   traffic=str(point.get("traffic", rec["scenario"].get("traffic", ""))),
                                   seed=int(rec["seed"])))
    return pd.concat(frames, ignore_index=True)


def lost_table(trips: pd.DataFrame) -> pd.DataFrame:
    """Per traffic level, sweep, policy, variant, fleet and trip: seeds run, lost and late (module
    docstring)."""
    t = trips.assign(lost=trips["status"].isin(["cancelled", "stranded"]),
                     late=(trips["status"] == "served") & (trips["departure_delay_s"] > LATE_S))
    key = ["traffic", "sweep", "policy", "variant", "fleet_buses"]
    seeds = t.groupby(key)["seed"].nunique().rename("seeds")
    per_trip = (t.groupby(key + ["trip_id", "line_id", "planned_departure_s"])
                .agg(seeds_lost=("lost", "sum"), seeds_late_3min=("late", "sum")).reset_index())
    out = per_trip.join(seeds, on=key)
    out[["seeds_lost", "seeds_late_3min"]] = out[["seeds_lost", "seeds_late_3min"]].astype(int)
    return out[list(COLUMNS)].sort_values(key + ["planned_departure_s", "trip_id"]).reset_index(drop=True)


def _hhmm(seconds: float) -> str:
    return f"{int(seconds // 3600):02d}:{int(seconds % 3600 // 60):02d}"


def _wide(table: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """Lost / late seeds per trip, one lettered column per traffic level, fleet, sweep, policy
    and variant (for reading), and the legend of the letters."""
    keys = ["traffic", "fleet_buses", "sweep", "policy", "variant"]
    groups = table.groupby(keys, sort=True)
    shown = table.loc[(table.seeds_lost > 0) | (table.seeds_late_3min > 0), ["planned_departure_s", "trip_id"]]
    rows = shown.drop_duplicates().sort_values(["planned_departure_s", "trip_id"])
    wide, legend = pd.DataFrame(index=[f"{_hhmm(d)} {trip}" for d, trip in rows.itertuples(index=False)]), []
    for k, ((traffic, fleet, sweep, policy, variant), g) in enumerate(groups):
        letter = chr(ord("A") + k) if k < 26 else f"c{k}"
        legend.append(f"{letter}: {traffic}, fleet.buses {fleet}, {sweep}: {policy}"
                      + (f" [{variant}]" if variant else "") + f", seeds run: {g.seeds.iloc[0]}")
        by_trip = g.set_index("trip_id")
        wide[letter] = [f"{by_trip.seeds_lost.get(trip, 0)} / {by_trip.seeds_late_3min.get(trip, 0)}"
                        for trip in rows.trip_id]
    return wide, legend


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m scenarios.trips_lost", description=__doc__.splitlines()[0],
                                 formatter_class=HelpFormatter, epilog="exit status: 0 done, 2 bad input, 1 a bug")
    ap.add_argument("dirs", type=Path, nargs="+", help="sweep run directories (with runs/)")
    ap.add_argument("--fleet", type=int, nargs="+", default=None, metavar="N",
                    help="only these fleet.buses (spares not counted; default: every fleet)")
    ap.add_argument("--out", type=Path, default=None, help="also write the table here (CSV)")
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)

    def body() -> int:
        # a run held by two directories (a walk and its bounded re-walk) is one day, counted once
        trips = pd.concat([trip_outcomes(d) for d in args.dirs], ignore_index=True).drop_duplicates(
            ["run_id", "mode", "trip_id"])
        if args.fleet is not None:
            have = sorted(trips.fleet_buses.unique())
            trips = trips[trips.fleet_buses.isin(args.fleet)]
            if trips.empty:
                raise InputError(f"--fleet: none of {args.fleet} was run (fleets run: "
                                 f"{', '.join(map(str, have))})")
        table = lost_table(trips)
        if args.out is not None:
            atomic_write(args.out, lambda p: table.to_csv(p, index=False))
        with pd.option_context("display.width", 200, "display.max_columns", 50, "display.max_rows", 500):
            wide, legend = _wide(table)
            print("seeds lost / seeds departed > 3 min late, per trip (trips never lost or late left out)")
            print("\n".join(legend))
            print(wide.to_string() if len(wide) else "(no trip lost or late)")
        return EXIT_OK

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
