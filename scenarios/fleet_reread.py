"""Re-read stored fleet-search walks with a stricter end rule, without running them again.

    python -m scenarios.fleet_reread RUNS.csv [RUNS.csv ...] --start-fleet F --top-fleet T
        [--confirm-below K] [--max-late-3min N] [--spares S] [--out OUT.csv]

A runs table has one row per (policy, seed, fleet) day a search ran, with the columns
``policy``, ``seed``, ``fleet_total`` (buses including the spares) and ``reliable`` (or
``trips_cancelled`` and ``stranded_buses``, from which it follows as the search decides); any of
``traffic`` and ``plugs`` present group the walks too (the tables in ``docs/fair_results/`` are
such tables). For every walk this replays :func:`scenarios.fleet_search.next_fleet` on the days
it ran, plainly (``--confirm-below 1``) and with ``K``, and says where each stands: ``found``
with its smallest reliable fleet, ``not reached``, or ``needs`` with the fleet the rule would
run next; then, per group, each policy's confirmed walks against ``static``'s seed by seed, and each
dispatcher's against ``dynamic_no_predictions``'s (fewer, as many, more buses, undecided while a
walk needs a run; sign test). Running the needed fleets (``python -m scenarios.fleet_search FILE --seeds S
--start-buses B --max-extra 0``) and adding their rows answers them; a walk may need more than
one such round.

With ``--max-late-3min N`` a day is reliable only when, besides, at most N of its departures
left more than 3 min late (as the search's option): ``reliable`` is then decided from
``trips_cancelled``, ``stranded_buses`` and ``late_departures_3min``, which the tables must have.

Fleets are ``fleet_total`` in and out; ``--start-fleet`` and ``--top-fleet`` count the spares
too (the round-10 walks: 13 and 16 with one spare).

Exit status: 0 done, 2 bad input (one line on stderr), 1 a bug.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from ecp.errors import InputError
from scenarios.cli import EXIT_OK, HelpFormatter, run_cli
from scenarios.fleet_search import fleet_comparison, next_fleet, reliable
from scenarios.outputs import atomic_write

__all__ = ["reread", "comparison", "comparisons", "read_runs", "main"]

_NEEDED = ("policy", "seed", "fleet_total", "reliable")
_GROUPS = ("traffic", "plugs")


def _status(known: dict[int, bool], start: int, top: int, spares: int, k: int) -> tuple[str, float]:
    """(status, fleet_total) of one walk: found at / not reached / needs a fleet run."""
    fleet, done = next_fleet(known, start - spares, 1, top - spares, k)
    if not done:
        return "needs", float(fleet + spares)
    return ("not reached", float("nan")) if fleet is None else ("found", float(fleet + spares))


def reread(runs: pd.DataFrame, start_fleet: int, top_fleet: int, confirm_below: int = 2,
           spares: int = 1) -> pd.DataFrame:
    """One row per walk (its groups, policy, seed): the plain walk's and the confirmed walk's
    status and fleet (``fleet_total``, spares included), and the fleets it ran."""
    groups = [c for c in _GROUPS if c in runs.columns] + ["policy", "seed"]
    rows = []
    for key, g in runs.groupby(groups, sort=True):
        known = {int(r.fleet_total) - spares: bool(r.reliable) for r in g.itertuples()}
        plain = _status(known, start_fleet, top_fleet, spares, 1)
        confirmed = _status(known, start_fleet, top_fleet, spares, confirm_below)
        rows.append(dict(zip(groups, key if isinstance(key, tuple) else (key,)),
                         plain_status=plain[0], plain_fleet=plain[1],
                         confirmed_status=confirmed[0], confirmed_fleet=confirmed[1],
                         confirm_below=confirm_below,
                         fleets_run=" ".join(f"{b + spares}{'' if ok else 'x'}" for b, ok in sorted(known.items()))))
    return pd.DataFrame(rows)


def comparison(table: pd.DataFrame, against: str = "static") -> pd.DataFrame:
    """The confirmed walks compared seed by seed with ``against``'s, as the search's
    ``fleet_comparison.csv`` (per group: fewer, same, more, undecided, sign test); empty
    when ``against`` is not among the policies."""
    if against not in set(table["policy"]):
        return pd.DataFrame()
    groups = [c for c in _GROUPS if c in table.columns]
    frames = []
    for key, g in (table.groupby(groups) if groups else [((), table)]):
        key = key if isinstance(key, tuple) else (key,)
        label = " ".join(f"{c}={v}" for c, v in zip(groups, key)) or "all"
        fleets = pd.DataFrame(dict(policy=g["policy"], traffic=label, seed=g["seed"],
                                   search=g["confirmed_status"].replace("needs", "unfinished"),
                                   smallest_fleet=g["confirmed_fleet"], top_fleet=float("inf")))
        frames.append(fleet_comparison(fleets, against).rename(columns={"traffic": "group"}))
    return pd.concat(frames, ignore_index=True)


def comparisons(table: pd.DataFrame) -> pd.DataFrame:
    """As the search's ``fleet_comparison.csv``: every policy against ``static``, and every
    dispatcher against ``dynamic_no_predictions`` (what the predictions add); each part empty
    where its reference policy has no walks."""
    frames = [comparison(table, "static"),
              comparison(table[table["policy"] != "static"], "dynamic_no_predictions")]
    frames = [f for f in frames if len(f)]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


_LATE_NEEDED = ("trips_cancelled", "stranded_buses", "late_departures_3min")


def read_runs(paths: list[Path], max_late_3min: int | None = None) -> pd.DataFrame:
    """The runs tables, checked: the needed columns, one row per walk and fleet; with
    ``max_late_3min`` the verdict is decided again with that lateness bound."""
    frames = []
    for path in paths:
        if not path.is_file():
            raise InputError(f"{path}: no such file")
        try:
            df = pd.read_csv(path)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: not a CSV table ({str(exc).splitlines()[0]})") from exc
        if max_late_3min is not None:
            lacking = [c for c in _LATE_NEEDED if c not in df.columns]
            if lacking:
                raise InputError(f"{path}: no column {lacking[0]!r} (--max-late-3min decides from "
                                 f"{', '.join(_LATE_NEEDED)})")
            df = df.assign(reliable=[reliable(r, max_late_3min) for r in df[list(_LATE_NEEDED)]
                                     .to_dict("records")])
        elif "reliable" not in df.columns and {"trips_cancelled", "stranded_buses"} <= set(df.columns):
            df = df.assign(reliable=[reliable(r) for r in df[["trips_cancelled", "stranded_buses"]]
                                     .to_dict("records")])
        missing = [c for c in _NEEDED if c not in df.columns]
        if missing:
            raise InputError(f"{path}: no column {missing[0]!r} (a runs table has {', '.join(_NEEDED)})")
        if not df["reliable"].isin([True, False]).all():
            raise InputError(f"{path}: column 'reliable' must be True or False")
        frames.append(df.assign(_file=str(path)))
    for col in _GROUPS:  # a table without a grouping column would be pooled across its values
        have = [p for p, f in zip(paths, frames) if col in f.columns]
        if have and len(have) < len(frames):
            lacking = next(p for p, f in zip(paths, frames) if col not in f.columns)
            raise InputError(f"{lacking}: no column {col!r} ({have[0]} has one; add it so the walks "
                             f"group alike)")
    runs = pd.concat(frames, ignore_index=True)
    key = [c for c in _GROUPS if c in runs.columns] + ["policy", "seed", "fleet_total"]
    verdicts = runs.groupby(key)["reliable"].transform("nunique")
    if (verdicts > 1).any():
        r = runs[verdicts > 1].iloc[0]
        raise InputError(f"{r._file}: policy {r.policy!r}, seed {r.seed}, fleet {r.fleet_total}: "
                         f"two rows that disagree on 'reliable'")
    return runs.drop_duplicates(key).drop(columns="_file")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m scenarios.fleet_reread", description=__doc__.splitlines()[0],
                                 formatter_class=HelpFormatter, epilog="exit status: 0 done, 2 bad input, 1 a bug")
    ap.add_argument("files", type=Path, nargs="+", help="runs tables (CSV)")
    ap.add_argument("--start-fleet", type=int, required=True, help="the walks' first fleet, spares included")
    ap.add_argument("--top-fleet", type=int, required=True, help="the walks' largest fleet, spares included")
    ap.add_argument("--confirm-below", type=int, default=2, metavar="K",
                    help="the K fleets under the smallest reliable one must be run and unreliable")
    ap.add_argument("--max-late-3min", type=int, default=None, metavar="N",
                    help="a reliable day also has at most N departures more than 3 min late")
    ap.add_argument("--spares", type=int, default=1, help="spares counted in fleet_total")
    ap.add_argument("--out", type=Path, default=None, help="also write the table here (CSV)")
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)

    def body() -> int:
        if args.confirm_below < 1:
            raise InputError(f"--confirm-below: expected an integer >= 1, got {args.confirm_below}")
        if args.spares < 0:
            raise InputError(f"--spares: expected an integer >= 0, got {args.spares}")
        if args.max_late_3min is not None and args.max_late_3min < 0:
            raise InputError(f"--max-late-3min: expected an integer >= 0, got {args.max_late_3min}")
        if not args.spares < args.start_fleet <= args.top_fleet:
            raise InputError(f"--start-fleet/--top-fleet: expected spares < start <= top, got "
                             f"{args.start_fleet} and {args.top_fleet} with {args.spares} spares")
        table = reread(read_runs(args.files, args.max_late_3min), args.start_fleet, args.top_fleet, args.confirm_below, args.spares)
        if args.out is not None:
            atomic_write(args.out, lambda p: table.to_csv(p, index=False))
        with pd.option_context("display.width", 180, "display.max_rows", 500):
            print(table.to_string(index=False))
            both = comparisons(table)
            print(both.round(3).to_string(index=False) if len(both)
                  else "(no policy to compare against: neither static nor dynamic_no_predictions walks)")
        return EXIT_OK

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
