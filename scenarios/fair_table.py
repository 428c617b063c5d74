"""The fair-comparison table from two SUMO sweeps (issue 12, items 8-9).

    python -m scenarios.fair_table SWEEP_DIR [SWEEP_DIR ...] [--out FILE.md]

Reads the finished runs of the sweeps (:func:`scenarios.sweep.read_results`) and labels each
mode's row as a policy: ``static`` (the competent baseline), ``dynamic`` (with the predictions,
``dynamic.use_predictions`` true) and ``dynamic_no_predictions``. Per traffic level it prints the
mean of every metric per policy and the difference of each dynamic policy to ``static``, paired
by seed (same scenario, same plan, same SUMO seed), mean ± 95 % t half-width (scipy.stats.t) with
n; and ``dyn - dyn_nopred`` for what the predictions add. It also checks the trip tables: the
smallest layover of any bus between two served trips (must be >= the minimum turnaround).
Exit status: 0 ok, 2 bad input (one line on stderr).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from ecp.errors import InputError
from scenarios.sweep import read_results, read_run, run_file_problem

METRICS = ("trips_served", "trips_cancelled", "stranded_buses", "late_departures_3min",
           "mean_departure_delay_s", "buses_used", "min_soc", "bus_minutes_below_reserve",
           "charging_cost_eur", "stored_energy_change_kwh", "net_charging_cost_eur",
           "layover_violations")
POLICIES = ("static", "dynamic", "dynamic_no_predictions")


def policy_rows(dirs) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(one row per run, mode with a ``policy`` column; every trip row with ``policy``)."""
    rows, trips = [], []
    for d in dirs:
        s, t, _ = read_results(Path(d))
        if s.empty:
            raise InputError(f"{d}: no finished runs")
        # use_predictions from each run's resolved scenario (a grid axis or a [set] override)
        uses = {}
        for path in sorted((Path(d) / "runs").glob("*.parquet")):
            if run_file_problem(path) is None:
                rec, _ = read_run(path)
                uses[rec["run_id"]] = bool(rec["scenario"]["dynamic"]["use_predictions"])
        pred = s["run_id"].map(uses).fillna(True)
        s = s.assign(policy=np.where(s["mode"] == "static", "static",
                                     np.where(pred.astype(bool), "dynamic", "dynamic_no_predictions")))
        rows.append(s)
        pol = s[["run_id", "mode", "policy"]]
        trips.append(t.merge(pol, on=["run_id", "mode"], how="left"))
    return pd.concat(rows, ignore_index=True), pd.concat(trips, ignore_index=True)


def min_layover_s(trips: pd.DataFrame) -> float:
    served = trips[trips["status"] == "served"].sort_values("actual_departure_s")
    gaps = [g["actual_departure_s"].to_numpy()[1:] - g["actual_arrival_s"].to_numpy()[:-1]
            for _, g in served.groupby(["run_id", "mode", "bus_id"])]
    gaps = np.concatenate(gaps) if gaps else np.array([])
    return float(gaps.min()) if len(gaps) else float("nan")


def paired(a: pd.DataFrame, b: pd.DataFrame, metric: str) -> tuple[float, float, int]:
    """Mean of a - b over seeds both have, its 95 % t half-width and n."""
    m = a.set_index("seed")[metric].astype(float) - b.set_index("seed")[metric].astype(float)
    m = m.dropna()
    n = len(m)
    if n == 0:
        return float("nan"), float("nan"), 0
    half = float(stats.t.ppf(0.975, n - 1) * m.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    return float(m.mean()), half, n


def table(summary: pd.DataFrame) -> str:
    out = []
    for level, g in summary.groupby("traffic", sort=False):
        by = {p: g[g["policy"] == p] for p in POLICIES}
        seeds = sorted(set.intersection(*(set(v["seed"]) for v in by.values() if len(v))))
        out.append(f"\n#### traffic {level} (seeds {', '.join(map(str, seeds))})\n")
        out.append("| metric | static | dynamic | dyn. no pred. | dynamic - static | no pred. - static | dynamic - no pred. |")
        out.append("|---|---|---|---|---|---|---|")
        for metric in METRICS:
            cells = [f"{by[p][metric].astype(float).mean():.2f}" if len(by[p]) else "-" for p in POLICIES]
            for x, y in (("dynamic", "static"), ("dynamic_no_predictions", "static"),
                         ("dynamic", "dynamic_no_predictions")):
                if len(by[x]) and len(by[y]):
                    mean, half, n = paired(by[x], by[y], metric)
                    cells.append(f"{mean:+.2f} ± {half:.2f} (n={n})" if np.isfinite(half) else f"{mean:+.2f} (n={n})")
                else:
                    cells.append("-")
            out.append(f"| {metric} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenarios.fair_table", description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="sweep output directories")
    ap.add_argument("--out", type=Path, default=None, help="also write the table (markdown) here")
    args = ap.parse_args(argv)
    try:
        for d in args.dirs:
            if not d.is_dir():
                raise InputError(f"{d}: not a sweep directory")
        summary, trips = policy_rows(args.dirs)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = table(summary)
    text += f"\nsmallest layover between two served trips of a bus, over every run: {min_layover_s(trips):.0f} s\n"
    print(text)
    if args.out is not None:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
