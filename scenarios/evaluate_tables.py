"""One row per evaluation: several ``scenarios.evaluate --out DIR`` results side by side.

    python -m scenarios.evaluate_tables DIR[=LABEL] [DIR[=LABEL] ...] [--modes paper,paper_fitted]
        [--battery]

Reads each ``DIR/trips.parquet`` (the evaluated trips; history runs are not in it) and prints a
Markdown table: the condition the trips were driven under (traffic level, truth, ablations
from the run names), trips and seeds (n), the mean and p95 traction WAPE of each mode, the
signed start error of the paper mode (prediction minus final, in % of the final), traction
(the ECP's measured U I) and battery energy per km, and the P10/P90 coverage at departure and
the P90 coverage along the trip of the modes that have an interval. Only trips that drove
their whole route are counted (``finished``). ``--battery`` adds each mode's battery-basis
WAPE and, where it has one, its battery interval's coverage.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from ecp.errors import InputError
from scenarios.cli import run_cli

DEFAULT_MODES = ("paper", "paper_fitted", "paper_fitted_driver", "adaptive", "calibrated")
#: interval column prefixes on the traction basis (``scenarios.evaluate.Evaluated.interval_prefix``;
#: the battery basis's have ``battery_`` before them) -> mode name
INTERVALS = (("", "calibrated"), ("paper_fitted_", "paper_fitted"), ("paper_", "paper"),
             ("calibrated_paced_", "calibrated_paced"), ("calibrated_live_", "calibrated_live"),
             ("calibrated_paced_live_", "calibrated_paced_live"))


def _condition(run: str) -> str:
    parts = run.split("-")  # level-s1[-ablate-a+b][-model]
    return "-".join(parts[2:]) or "default"


def row_of(trips: pd.DataFrame, label: str, modes=DEFAULT_MODES, battery: bool = False) -> dict:
    """The table row of one evaluation's trips (see the module docstring)."""
    ok = trips[trips["finished"] & trips["wape_percent"].notna()]
    if ok.empty:
        raise InputError(f"{label}: no finished trip with a WAPE")
    km = ok["distance_km"].sum()
    row = dict(evaluation=label, traffic=",".join(dict.fromkeys(ok["traffic"])),
               condition=",".join(dict.fromkeys(ok["run"].map(_condition))),
               trips=len(ok), seeds=ok["seed"].nunique())
    for mode in modes:
        col = "wape_percent" if mode == "paper" else f"wape_{mode}_percent"
        if col in ok and ok[col].notna().any():
            row[f"{mode} WAPE %"] = ok[col].mean()
            row[f"{mode} p95 %"] = ok[col].quantile(0.95)
    signed = 100.0 * (ok["predicted_at_start_kwh"] - ok["energy_consumed_kwh"]) / ok["energy_consumed_kwh"]
    row["paper start error %"] = signed.mean()
    row["traction kWh/km"] = ok["energy_consumed_kwh"].sum() / km
    row["battery kWh/km"] = ok["energy_battery_true_kwh"].sum() / km
    for pre, mode in INTERVALS:
        if mode in modes and f"{pre}interval_covers_start" in ok and ok[f"{pre}interval_covers_start"].notna().any():
            row[f"{mode} P10-P90 cover start"] = ok[f"{pre}interval_covers_start"].mean()
            row[f"{mode} P90 cover start"] = ok[f"{pre}p90_covers_start"].mean()
            row[f"{mode} P90 cover along"] = ok[f"{pre}p90_coverage_points"].mean()
    if battery:
        for mode in modes:
            col = f"wape_battery_{mode}_percent"
            if col in ok and ok[col].notna().any():
                row[f"{mode} battery WAPE %"] = ok[col].mean()
        for pre, mode in INTERVALS:
            pre = f"battery_{pre}"
            if mode in modes and f"{pre}p90_covers_start" in ok and ok[f"{pre}p90_covers_start"].notna().any():
                row[f"{mode} battery P90 cover start"] = ok[f"{pre}p90_covers_start"].mean()
                row[f"{mode} battery P90 cover along"] = ok[f"{pre}p90_coverage_points"].mean()
    return row


def markdown(table: pd.DataFrame) -> str:
    cols = list(table.columns)
    fmt = lambda v: (f"{v:.2f}" if isinstance(v, (float, np.floating)) else str(v))  # noqa: E731
    lines = ["| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    lines += ["| " + " | ".join(fmt(v) for v in r) + " |" for r in table.itertuples(index=False)]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenarios.evaluate_tables",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", metavar="DIR[=LABEL]")
    ap.add_argument("--modes", default=",".join(DEFAULT_MODES))
    ap.add_argument("--battery", action="store_true",
                    help="add the battery-basis WAPE and interval coverage of each mode")
    args = ap.parse_args(argv)

    def body() -> int:
        modes = tuple(m.strip() for m in args.modes.split(",") if m.strip())
        rows = []
        for item in args.dirs:
            d, _, label = item.partition("=")
            path = Path(d) / "trips.parquet"
            if not path.is_file():
                raise InputError(f"{d}: no trips.parquet (run python -m scenarios.evaluate --out {d})")
            rows.append(row_of(pd.read_parquet(path), label or Path(d).name, modes,
                               args.battery))
        print(markdown(pd.DataFrame(rows)))
        return 0

    return run_cli(body)


if __name__ == "__main__":
    raise SystemExit(main())
