"""Where a day's energy goes, per run and policy, and paired against static (docs/fair.md round 24).

    python -m scenarios.energy_split SWEEP_DIR [SWEEP_DIR ...] [--out PREFIX]

For every finished run and mode of the sweep directories, the energy the chargers delivered split
by where it went (all kWh, over the whole fleet of the day):

* ``energy_driven_kwh``: what the packs gave on trips and deadheads (terminal energy), of it
  ``trips_battery_kwh`` on served trips = ``trips_traction_kwh`` + ``trips_aux_kwh``, and
  ``driven_off_served_trips_kwh`` the rest (a bus waiting to be let into SUMO, a trip cut short);
* ``energy_not_driving_kwh`` = charged - driven - stored change, split exactly into
  ``energy_parked_kwh`` (the packs while standing unplugged), ``energy_aux_plugged_kwh`` (the
  chargers feeding the auxiliaries of plugged buses), ``energy_battery_loss_kwh`` (the packs'
  internal losses, on trips ``trips_battery_loss_kwh``) and ``energy_soc_valuation_kwh``: the
  stored energy is booked as SOC x nominal capacity, the packs' chemistry (their OCV curve)
  holds more or less per SOC point, and this is the difference of the two over the day (an
  accounting term, not energy spent);
* ``cabin_at_departure_mean_c`` and ``departures_cabin_below_5c``: the cabins the served trips
  left with.

Paired by seed within each grid point (every axis but ``fleet.buses`` is a variant): each other
policy minus ``static``, mean, 95 % t half-width and the seeds where it is higher; the
``matched_*`` rows sum only the trips both sides served, so a trip served by one side only does
not count as energy. ``--out PREFIX`` writes ``PREFIX_runs.csv`` and ``PREFIX_paired.csv``.
Exit status: 0 done, 2 bad input (one line on stderr), 1 a bug.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from ecp.errors import InputError
from scenarios.cli import EXIT_OK, HelpFormatter, run_cli
from scenarios.fleet_search import policy_of
from scenarios.outputs import atomic_write
from scenarios.sweep import trusted_runs

__all__ = ["run_rows", "matched_trips", "paired_table", "main"]

#: per-trip columns the split needs (runs made before round 24 lack the last four)
TRIP_TRUTH = ("energy_battery_true_kwh", "energy_traction_true_kwh", "energy_aux_true_kwh",
              "energy_battery_loss_true_kwh", "cabin_at_departure_c")
SUMMARY = ("net_charging_cost_eur", "charging_cost_eur", "energy_charged_kwh", "stored_energy_change_kwh",
           "energy_driven_kwh", "energy_parked_kwh", "energy_aux_plugged_kwh", "energy_battery_loss_kwh",
           "trips_served")
COLD_C = 5.0


def _runs(directory: Path) -> list[tuple[dict, pd.DataFrame]]:
    out = []
    for path, rec, trips in trusted_runs(directory):
        missing = [c for c in TRIP_TRUTH if c not in trips.columns]
        if missing:
            raise InputError(f"{path}: its trips lack {', '.join(missing)} (a run made before the energy "
                             f"split was recorded; re-run it)")
        out.append((rec, trips))
    return out


def run_rows(directories) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(one row per run and mode with the split of the module docstring; their served trips)."""
    rows, served = [], []
    for d in directories:
        for rec, trips in _runs(d):
            point = dict(rec["point"])
            variant = ", ".join(f"{k}={v}" for k, v in point.items() if k != "fleet.buses")
            for s in rec["summaries"]:
                mode = s["mode"]
                t = trips[(trips["mode"] == mode) & (trips["status"] == "served")]
                key = dict(sweep=str(rec["sweep"]), variant=variant, policy=policy_of(mode, rec["scenario"]),
                           fleet_buses=int(rec["scenario"]["fleet"]["buses"]), seed=int(rec["seed"]))
                rows.append({**key, **{k: float(s[k]) for k in SUMMARY}, **_split(s, t)})
                served.append(t.assign(**key))
    return pd.DataFrame(rows), pd.concat(served, ignore_index=True)


def _split(s: dict, t: pd.DataFrame) -> dict:
    not_driving = s["energy_charged_kwh"] - s["energy_driven_kwh"] - s["stored_energy_change_kwh"]
    cabin = t["cabin_at_departure_c"].to_numpy(float)
    return dict(
        energy_not_driving_kwh=not_driving,
        energy_soc_valuation_kwh=not_driving - s["energy_parked_kwh"] - s["energy_aux_plugged_kwh"]
        - s["energy_battery_loss_kwh"],
        trips_battery_kwh=float(t["energy_battery_true_kwh"].sum()),
        trips_traction_kwh=float(t["energy_traction_true_kwh"].sum()),
        trips_aux_kwh=float(t["energy_aux_true_kwh"].sum()),
        trips_battery_loss_kwh=float(t["energy_battery_loss_true_kwh"].sum()),
        driven_off_served_trips_kwh=s["energy_driven_kwh"] - float(t["energy_battery_true_kwh"].sum()),
        cabin_at_departure_mean_c=float(cabin.mean()) if len(cabin) else float("nan"),
        departures_cabin_below_5c=int((cabin < COLD_C).sum()))


_KEY = ["sweep", "variant", "fleet_buses", "seed"]


def matched_trips(served: pd.DataFrame) -> pd.DataFrame:
    """Per grid point, fleet, seed and policy other than static: that policy minus static summed
    over the trips both served (``matched_*`` kWh; ``matched_cabin_at_departure_c``: the mean
    difference per trip; ``matched_trips``: how many)."""
    rows = []
    for key, g in served.groupby(_KEY):
        base = g[g["policy"] == "static"]
        for pol, o in g[g["policy"] != "static"].groupby("policy"):
            j = base.merge(o, on="trip_id", how="inner", suffixes=("_static", "_other"))
            d = {c: j[f"{c}_other"] - j[f"{c}_static"] for c in TRIP_TRUTH}
            rows.append({**dict(zip(_KEY, key)), "policy": pol, "matched_trips": len(j),
                         "matched_trips_battery_kwh": float(d["energy_battery_true_kwh"].sum()),
                         "matched_trips_traction_kwh": float(d["energy_traction_true_kwh"].sum()),
                         "matched_trips_aux_kwh": float(d["energy_aux_true_kwh"].sum()),
                         "matched_trips_battery_loss_kwh": float(d["energy_battery_loss_true_kwh"].sum()),
                         "matched_cabin_at_departure_c": float(d["cabin_at_departure_c"].mean())
                         if len(j) else float("nan")})
    return pd.DataFrame(rows)


def paired_table(runs: pd.DataFrame, matched: pd.DataFrame) -> pd.DataFrame:
    """Per grid point, fleet, policy and quantity: static's mean, the policy's, their paired
    difference (mean, 95 % t half-width, seeds higher, n)."""
    quantities = [c for c in runs.columns if c not in _KEY + ["policy"]]
    by_policy = {k: g.set_index("seed") for k, g in matched.groupby(_KEY[:-1] + ["policy"])} if len(matched) else {}
    out = []
    for key, g in runs.groupby(_KEY[:-1]):
        base = g[g["policy"] == "static"].set_index("seed")
        for pol, o in g[g["policy"] != "static"].groupby("policy"):
            o = o.set_index("seed")
            seeds = base.index.intersection(o.index)
            diffs = {q: (o.loc[seeds, q] - base.loc[seeds, q]).to_numpy(float) for q in quantities}
            m = by_policy.get((*key, pol))
            for q in [] if m is None else [c for c in m.columns if c.startswith("matched_")]:
                diffs[q] = m.loc[m.index.intersection(seeds), q].to_numpy(float)
            for q, x in diffs.items():
                means = (float(base.loc[seeds, q].mean()), float(o.loc[seeds, q].mean())) if q in quantities \
                    else (float("nan"), float("nan"))
                out.append({**dict(zip(_KEY[:-1], key)), "policy": pol, "quantity": q,
                            "static_mean": means[0], "policy_mean": means[1], **_interval(x)})
    return pd.DataFrame(out)


def _interval(x: np.ndarray) -> dict:
    n = len(x)
    half = float(stats.t.ppf(0.975, n - 1) * x.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    return dict(diff_mean=float(x.mean()) if n else float("nan"), diff_ci95=half,
                seeds_higher=int((x > 0).sum()), n=n)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m scenarios.energy_split", description=__doc__.splitlines()[0],
                                 formatter_class=HelpFormatter, epilog="exit status: 0 done, 2 bad input, 1 a bug")
    ap.add_argument("dirs", type=Path, nargs="+", help="sweep run directories (with runs/)")
    ap.add_argument("--out", type=str, default=None, metavar="PREFIX",
                    help="also write PREFIX_runs.csv and PREFIX_paired.csv")
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)

    def body() -> int:
        runs, served = run_rows(args.dirs)
        table = paired_table(runs, matched_trips(served))
        if args.out is not None:
            atomic_write(f"{args.out}_runs.csv", lambda p: runs.to_csv(p, index=False))
            atomic_write(f"{args.out}_paired.csv", lambda p: table.to_csv(p, index=False))
        with pd.option_context("display.width", 200, "display.max_columns", 20, "display.max_rows", 500):
            for (variant, fleet, pol), g in table.groupby(["variant", "fleet_buses", "policy"], sort=False):
                print(f"\n{pol} - static, {variant or 'no variant'}, fleet.buses {fleet}")
                print(g[["quantity", "static_mean", "policy_mean", "diff_mean", "diff_ci95", "seeds_higher", "n"]]
                      .round(3).to_string(index=False))
        return EXIT_OK

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
