"""A sweep's results as one report: static vs dynamic, fleet needed, WAPE, paired confidence.

    python -m scenarios.report DIR [--format html|md]

Reads the finished runs of a sweep directory (``python -m scenarios.sweep``) and writes into
``DIR/report/``: ``report.html`` (self-contained: the PNGs embedded as base64) or ``report.md``
with the PNGs beside it, and every table as CSV:

- ``comparison.csv``: per grid point (every axis but the seed) and metric, the mean of each
  mode over seeds and the paired difference dynamic - static (paired by run: same point, same
  seed, same plan) with its 95 % t-interval (scipy.stats.t) and n;
- ``fleet_needed.csv``: per mode and traffic level (and any other axis), the smallest fleet
  size of the grid whose runs (every seed) had no stranded bus and no cancelled trip, or
  "not reached";
- ``wape_by_traffic.csv``: the ECP's mean WAPE per traffic level and mode over runs, with the
  seed paper's 3.1 %;
- ``prediction_modes.csv`` (when ``prediction_mode`` is a grid axis): per other grid point,
  prediction variant (``prediction_mode``, ``dynamic.plan_on``, ``probe_speeds``) and metric,
  the dynamic dispatcher's mean and the paired difference against the paper mode planned on
  its point prediction without probe speeds.

The text only states what the intervals say (excludes 0 or not) and always shows n.

Only run files that read back whole are used (:func:`scenarios.sweep.run_file_problem`); the
ones ignored are named on stderr and in the report. ``DIR/report/`` is written as a staged
directory (:func:`scenarios.outputs.staged_output`): complete with ``manifest.json`` or, on
any failure, the previous report untouched.
Exit status: 0 ok, 2 bad input (one line on stderr), 1 a bug.
"""
from __future__ import annotations

import argparse
import base64
import html
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from ecp.errors import InputError
from scenarios.cli import EXIT_OK, HelpFormatter, run_cli
from scenarios.outputs import MANIFEST, MARKER, is_complete, staged_output

__all__ = ["METRICS", "PAPER_WAPE_PERCENT", "build_report", "compare_modes", "compare_predictions", "fleet_needed",
           "paired_interval", "wape_by_traffic", "main"]

PAPER_WAPE_PERCENT = 3.1
TRAFFIC_ORDER = ("none", "light", "medium", "heavy")
#: metric column -> label in the report (lower is better for all of them)
METRICS = {"late_departures_1min": "late departures (> 1 min)",
           "late_departures_3min": "late departures (> 3 min)",
           "stranded_buses": "stranded buses",
           "trips_cancelled": "trips cancelled",
           "charging_cost_eur": "charging cost [EUR]",
           "mean_departure_delay_s": "mean departure delay [s]"}
PLOT_METRICS = ("late_departures_1min", "stranded_buses", "trips_cancelled", "charging_cost_eur")
FLEET_AXIS = "fleet.buses"


# ------------------------------------------------------------------------------ statistics
def paired_interval(diff: np.ndarray, level: float = 0.95) -> tuple[float, float, float, int]:
    """Mean of paired differences and its two-sided t-interval: (mean, low, high, n).

    n < 2 gives NaN bounds (no interval from one pair); zero spread gives low = high = mean.
    """
    from scipy import stats

    d = np.asarray(diff, dtype=float)
    d = d[np.isfinite(d)]
    n = int(d.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(d.mean())
    if n < 2:
        return mean, math.nan, math.nan, n
    sem = float(d.std(ddof=1)) / math.sqrt(n)
    if sem == 0.0:
        return mean, mean, mean, n
    low, high = stats.t.interval(level, n - 1, loc=mean, scale=sem)
    return mean, float(low), float(high), n


def _verdict(mean: float, low: float, high: float, n: int) -> str:
    if n == 0:
        return "no paired runs"
    if n < 2 or math.isnan(low):
        return "n=1: no interval"
    if low == high:  # zero spread: a t-interval says nothing more than "every pair alike"
        if mean == 0.0:
            return "no difference in any pair"
        return f"dynamic {'higher' if mean > 0 else 'lower'} by {abs(mean):g} in every pair (no spread)"
    if low > 0:
        return "dynamic higher (interval excludes 0)"
    if high < 0:
        return "dynamic lower (interval excludes 0)"
    return "no clear difference (interval includes 0)"


def _point_axes(summary: pd.DataFrame, axes: list[str]) -> list[str]:
    return [a for a in axes if a in summary.columns]


def _traffic_sort(df: pd.DataFrame, cols: list[str]) -> pd.DataFrame:
    if "traffic" in df.columns:
        key = {lv: i for i, lv in enumerate(TRAFFIC_ORDER)}
        return df.sort_values(cols, key=lambda s: s.map(key) if s.name == "traffic" else s, kind="stable")
    return df.sort_values(cols, kind="stable") if cols else df


def _paired(v: pd.DataFrame, base: pd.DataFrame, metrics) -> list[dict]:
    """Per metric present: the means of ``v`` and ``base`` and their paired difference
    v - base over the index both share (runs or seeds), with its 95 % t-interval and verdict."""
    both = v.index.intersection(base.index)
    out = []
    for m in metrics:
        if m not in v.columns:
            continue
        mean, low, high, n = paired_interval(
            (v.loc[both, m].astype(float) - base.loc[both, m].astype(float)).to_numpy())
        out.append({"metric": m, "mean": v[m].astype(float).mean() if len(v) else math.nan,
                    "base_mean": base[m].astype(float).mean() if len(base) else math.nan,
                    "diff": {"diff_mean": mean, "diff_ci95_low": low, "diff_ci95_high": high,
                             "n_pairs": n},
                    "verdict": _verdict(mean, low, high, n)})
    return out


def compare_modes(summary: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    """Per grid point and metric: mode means over seeds and the paired dynamic - static interval."""
    pts = _point_axes(summary, axes)
    rows = []
    groups = summary.groupby(pts, sort=False, dropna=False) if pts else [((), summary)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        st = g[g["mode"] == "static"].set_index("run_id")
        dy = g[g["mode"] == "dynamic"].set_index("run_id")
        for r in _paired(dy, st, METRICS):
            rows.append({**dict(zip(pts, key)), "metric": r["metric"], "static_mean": r["base_mean"],
                         "dynamic_mean": r["mean"], **r["diff"], "verdict": r["verdict"]})
    return _traffic_sort(pd.DataFrame(rows), pts)


#: grid axes that choose the prediction and how the dispatcher plans on it, with the value each
#: takes in the baseline every variant is paired with (the paper mode on its point prediction)
PREDICTION_AXES = {"prediction_mode": "paper", "dynamic.plan_on": "point", "probe_speeds": False}
#: extra per-run metrics of the prediction comparison (lower is better, as in METRICS)
PREDICTION_METRICS = {**METRICS, "bus_minutes_below_reserve": "bus-minutes below the reserve SOC",
                      "spares_used": "spare buses called in",
                      "battery_pe_start_mean_percent": "|error| of the dispatcher's energy at start [%]"}


def compare_predictions(summary: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    """Per other grid point, prediction variant and metric: the dynamic dispatcher's mean over
    seeds with each prediction variant (the values of the :data:`PREDICTION_AXES` on the grid)
    against the baseline (paper mode, point prediction, no probe speeds), paired by seed (same
    point otherwise: same traffic, plan and plant)."""
    pred_axes = [a for a in PREDICTION_AXES if a in axes and a in summary.columns]
    if "prediction_mode" not in pred_axes:
        return pd.DataFrame()
    others = [a for a in _point_axes(summary, axes) if a not in pred_axes]
    dyn = summary[summary["mode"] == "dynamic"]
    is_base = np.logical_and.reduce([dyn[a] == PREDICTION_AXES[a] for a in pred_axes])
    is_base = pd.Series(is_base, index=dyn.index)
    rows = []
    groups = dyn.groupby(others, sort=False, dropna=False) if others else [((), dyn)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        base = g[is_base.loc[g.index]].set_index("seed")
        for variant, v in g[~is_base.loc[g.index]].groupby(pred_axes, sort=False):
            variant = variant if isinstance(variant, tuple) else (variant,)
            for r in _paired(v.set_index("seed"), base, PREDICTION_METRICS):
                rows.append({**dict(zip(others, key)), **dict(zip(pred_axes, variant)),
                             "metric": r["metric"], "variant_mean": r["mean"],
                             "baseline_mean": r["base_mean"], **r["diff"],
                             "verdict": r["verdict"].replace("dynamic", "variant")})
    return _traffic_sort(pd.DataFrame(rows), others) if rows else pd.DataFrame()


def fleet_needed(summary: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    """Smallest fleet size (regular buses) whose runs had no stranded bus and no cancelled trip.

    Per mode and every axis except the fleet size and the seed. A fleet size counts only if
    every one of its runs (all seeds) was clean; ``n_runs`` says how many runs that was.
    """
    others = [a for a in _point_axes(summary, axes) if a != FLEET_AXIS]
    rows = []
    for key, g in summary.groupby(others + ["mode"], sort=False):
        key = key if isinstance(key, tuple) else (key,)
        clean = g.assign(clean=(g["stranded_buses"].fillna(1) == 0) & (g["trips_cancelled"].fillna(1) == 0))
        by_size = clean.groupby("fleet_buses").agg(all_clean=("clean", "all"), n_runs=("clean", "size"))
        ok = by_size[by_size["all_clean"]]
        sizes = sorted(int(s) for s in by_size.index)
        rows.append({**dict(zip(others + ["mode"], key)),
                     "buses_needed_for_zero_stranded": str(int(ok.index.min())) if len(ok) else "not reached",
                     "fleet_sizes_tried": ", ".join(map(str, sizes)),
                     "n_runs_at_that_size": int(ok.loc[ok.index.min(), "n_runs"]) if len(ok) else int(len(g)),
                     "spares": ", ".join(map(str, sorted(set(int(x) for x in g["fleet_spares"]))))})
    return _traffic_sort(pd.DataFrame(rows), others + ["mode"])


def wape_by_traffic(summary: pd.DataFrame) -> pd.DataFrame:
    """The ECP's mean WAPE over runs per traffic level and mode (a run's value: its trip mean)."""
    rows = []
    for (level, mode), g in summary.groupby(["traffic", "mode"], sort=False):
        w = g["wape_mean_percent"].astype(float).dropna().to_numpy()
        _, low, high, n = paired_interval(w)  # a one-sample t-interval of the mean
        rows.append({"traffic": level, "mode": mode, "wape_mean_percent": float(w.mean()) if n else math.nan,
                     "wape_ci95_low_percent": low, "wape_ci95_high_percent": high,
                     "wape_min_percent": float(w.min()) if n else math.nan,
                     "wape_max_percent": float(w.max()) if n else math.nan,
                     "n_runs": n, "paper_wape_percent": PAPER_WAPE_PERCENT})
    return _traffic_sort(pd.DataFrame(rows), ["traffic", "mode"])


# ------------------------------------------------------------------------------ plots
def _label(row: pd.Series, axes: list[str]) -> str:
    return "\n".join(f"{a.rsplit('.', 1)[-1]}={row[a]}" for a in axes)


def _plot_comparison(cmp: pd.DataFrame, axes: list[str], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(10, 6.5))
    for ax, m in zip(axs.flat, PLOT_METRICS):
        t = cmp[cmp["metric"] == m].reset_index(drop=True)
        x = np.arange(len(t))
        for dx, col, name in ((-0.2, "static_mean", "static plan"), (0.2, "dynamic_mean", "dynamic dispatcher")):
            bars = ax.bar(x + dx, t[col], 0.4, label=name)
            ax.bar_label(bars, fmt="%.3g", fontsize=6, padding=1)  # a zero bar is a visible "0"
        ax.set_xticks(x, [_label(r, axes) for _, r in t.iterrows()], fontsize=7)
        ax.set_xlim(-0.6, max(len(t), 1) - 0.4)
        ax.set_ylabel(f"mean {METRICS[m]}", fontsize=8)
        values = t[["static_mean", "dynamic_mean"]].to_numpy(float)
        if not np.nanmax(np.abs(values), initial=0.0) > 0:  # all zero: say so, no +-0.04 axis
            ax.set_ylim(0, 1)
            ax.text(0.5, 0.5, "0 in every run of both modes", transform=ax.transAxes, ha="center",
                    va="center", fontsize=9, color="0.35")
        else:
            ax.set_ylim(min(0.0, float(np.nanmin(values)) * 1.1), float(np.nanmax(values)) * 1.15)
        ax.set_title(f"{METRICS[m]} (mean over n={int(t['n_pairs'].max()) if len(t) else 0} seeds)",
                     fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axs.flat[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_differences(cmp: pd.DataFrame, axes: list[str], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(10, 6.5))
    for ax, m in zip(axs.flat, PLOT_METRICS):
        t = cmp[cmp["metric"] == m].reset_index(drop=True)
        x = np.arange(len(t))
        lo = (t["diff_mean"] - t["diff_ci95_low"]).fillna(0.0).to_numpy()
        hi = (t["diff_ci95_high"] - t["diff_mean"]).fillna(0.0).to_numpy()
        ax.errorbar(x, t["diff_mean"], yerr=[lo, hi], fmt="o", capsize=4)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(x, [_label(r, axes) for _, r in t.iterrows()], fontsize=7)
        ax.set_xlim(-0.6, max(len(t), 1) - 0.4)
        ax.set_ylabel(f"dynamic - static:\n{METRICS[m]}", fontsize=8)
        ends = np.concatenate([t["diff_mean"].to_numpy(float), t["diff_ci95_low"].to_numpy(float),
                               t["diff_ci95_high"].to_numpy(float)])
        if not np.nanmax(np.abs(ends), initial=0.0) > 0:  # every pair equal: a plain +-1 axis
            ax.set_ylim(-1, 1)
            ax.text(0.5, 0.8, "no difference in any pair", transform=ax.transAxes, ha="center",
                    fontsize=9, color="0.35")
        else:
            span = float(np.nanmax(ends) - np.nanmin(ends)) or float(np.nanmax(np.abs(ends)))
            ax.set_ylim(min(0.0, float(np.nanmin(ends))) - 0.12 * span, max(0.0, float(np.nanmax(ends))) + 0.12 * span)
        ax.set_title(f"dynamic - static: {METRICS[m]}, 95 % t-interval", fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_wape(w: pd.DataFrame, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    levels = [lv for lv in TRAFFIC_ORDER if lv in set(w["traffic"])]
    for k, (mode, g) in enumerate(w.groupby("mode", sort=False)):
        g = g.set_index("traffic").reindex(levels)
        x = np.arange(len(levels)) + (k - 0.5) * 0.12
        lo = (g["wape_mean_percent"] - g["wape_ci95_low_percent"]).fillna(0.0).to_numpy()
        hi = (g["wape_ci95_high_percent"] - g["wape_mean_percent"]).fillna(0.0).to_numpy()
        ax.errorbar(x, g["wape_mean_percent"], yerr=[lo, hi], fmt="o-", capsize=4,
                    label=f"ECP in {mode} runs (n runs: {', '.join(str(int(v)) for v in g['n_runs'].fillna(0))})")
    ax.axhline(PAPER_WAPE_PERCENT, color="k", ls="--", lw=1, label="seed paper: 3.1 %")
    ax.set_xticks(np.arange(len(levels)), levels)
    ax.set_xlim(-0.5, len(levels) - 0.5)
    ax.set_xlabel("background traffic")
    ax.set_ylabel("mean WAPE per run [%]")
    # never clip an interval: a t-interval of a mean of few runs can reach below 0 %
    low = float(np.nanmin(w["wape_ci95_low_percent"].to_numpy(float), initial=0.0))
    ax.set_ylim(bottom=min(0.0, low * 1.1))
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------ documents
def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        return "-" if not math.isfinite(float(v)) else f"{float(v):.2f}"
    return str(v)


def _md_table(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines)


def _html_table(df: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row) + "</tr>"
                   for row in df.itertuples(index=False))
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _findings(cmp: pd.DataFrame, axes: list[str]) -> list[str]:
    """One sentence per (point, metric) whose interval excludes 0; nothing else is claimed."""
    out = []
    for _, r in cmp.iterrows():
        if r["verdict"].startswith("dynamic"):
            where = ", ".join(f"{a} = {r[a]}" for a in axes if a in r) or "all runs"
            out.append(f"{where}: {METRICS[r['metric']]}, dynamic - static = {r['diff_mean']:.2f} "
                       f"[{r['diff_ci95_low']:.2f}, {r['diff_ci95_high']:.2f}] (95 % t-interval, "
                       f"n = {int(r['n_pairs'])} paired seeds; {r['verdict']})")
    return out


def _prediction_finding(r: pd.Series, others: list[str], pred_axes: list[str]) -> str:
    where = ", ".join(f"{a} = {r[a]}" for a in others) or "all runs"
    variant = ", ".join(f"{a} = {r[a]}" for a in pred_axes)
    return (f"{where}: {variant}: {PREDICTION_METRICS[r['metric']]} {r['diff_mean']:+.2f} "
            f"[{r['diff_ci95_low']:.2f}, {r['diff_ci95_high']:.2f}] against the baseline "
            f"(n = {int(r['n_pairs'])} paired seeds; {r['verdict']})")


#: the files a report directory holds (an old report without a manifest is replaced only if
#: it holds nothing else)
REPORT_FILES = {"report.html", "report.md", "comparison.csv", "fleet_needed.csv", "wape_by_traffic.csv",
                "prediction_modes.csv", "comparison.png", "differences.png", "wape_by_traffic.png",
                MANIFEST, MARKER}


def read_sweep_meta(results: Path) -> dict:
    """``results/sweep.json`` ({} when absent); empty or corrupt is a one-line InputError."""
    path = Path(results) / "sweep.json"
    if not path.exists():
        return {}
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError
        what = "an empty file" if path.stat().st_size == 0 else f"not valid JSON ({str(exc).splitlines()[0]})"
        raise InputError(f"{path}: {what}; run the sweep again to rewrite it") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("grid", {}), dict):
        raise InputError(f"{path}: expected the sweep's JSON object with a \"grid\" object")
    return meta


def build_report(results: Path, fmt: str = "html") -> Path:
    """Write the report and its CSV tables into ``results/report``; returns the document's path."""
    from scenarios.sweep import read_results

    results = Path(results)
    if not results.is_dir():
        raise InputError(f"{results}: not a directory")
    if fmt not in ("html", "md"):
        raise InputError(f"--format: expected html or md, got {fmt!r}")
    meta = read_sweep_meta(results)
    ignored: list = []
    summary, _, failures = read_results(results, ignored)
    for path, why in ignored:
        print(f"{path.relative_to(results)}: ignored: {why}", file=sys.stderr)
    if summary.empty:
        raise InputError(f"{results}: no finished runs in {results / 'runs'}"
                         + (f" ({len(ignored)} unreadable file(s) ignored)" if ignored else ""))
    axes = [a for a in meta.get("grid", {})] or [c for c in ("traffic", FLEET_AXIS) if c in summary.columns]
    final = results / "report"
    if final.is_dir() and not is_complete(final) and {p.name for p in final.iterdir()} <= REPORT_FILES:
        import shutil
        shutil.rmtree(final)  # a report of an earlier version (no manifest): only report files
    with staged_output(final) as out:
        doc = _write_report(results, out, fmt, summary, failures, meta, axes, ignored)
    return final / doc.name


def _write_report(results: Path, out: Path, fmt: str, summary: pd.DataFrame, failures: list,
                  meta: dict, axes: list[str], ignored: list) -> Path:
    """The tables as CSV, the figures, and the report document (html or md) in ``out``."""
    cmp = compare_modes(summary, axes)
    need = fleet_needed(summary, axes)
    wape = wape_by_traffic(summary)
    cmp.to_csv(out / "comparison.csv", index=False)
    pred = compare_predictions(summary, axes)
    if not pred.empty:
        pred.to_csv(out / "prediction_modes.csv", index=False)
    need.to_csv(out / "fleet_needed.csv", index=False)
    wape.to_csv(out / "wape_by_traffic.csv", index=False)
    pts = _point_axes(summary, axes)
    per_run = summary.groupby(pts + ["mode"], sort=False)[list(METRICS)].mean().reset_index() if pts else None
    # html embeds the PNGs, so they are drawn in a scratch directory; md keeps them beside it
    scratch = tempfile.TemporaryDirectory(prefix="report-")
    where = out if fmt == "md" else Path(scratch.name)
    pngs = {"comparison": where / "comparison.png", "differences": where / "differences.png",
            "wape": where / "wape_by_traffic.png"}
    _plot_comparison(cmp, pts, pngs["comparison"])
    _plot_differences(cmp, pts, pngs["differences"])
    _plot_wape(wape, pngs["wape"])
    title = str(meta.get("name", results.name))
    sections = _report_sections(results, summary, failures, meta, ignored, cmp, need, wape, pred, pts, per_run)
    if fmt == "md":
        return _render_md(out, title, sections, pngs)
    doc = _render_html(out, title, sections, pngs)
    scratch.cleanup()
    return doc


def _report_sections(results: Path, summary: pd.DataFrame, failures: list, meta: dict, ignored: list,
                     cmp, need, wape, pred, pts, per_run) -> list:
    """The report's (title, items) sections; an item is a sentence, ("img", name) or ("table", frame)."""
    n_runs = summary["run_id"].nunique()
    expected = len(meta.get("runs", [])) or n_runs
    seeds = sorted(int(s) for s in summary["seed"].unique())
    header = (f"Sweep {meta.get('name', results.name)!r}: {n_runs} of {expected} runs finished, "
              f"{len(failures)} failed; seeds {seeds}; modes {sorted(summary['mode'].unique())}; "
              f"grid axes {pts}; until {meta.get('until') or 'end of service'}."
              + (f" {len(ignored)} unreadable run file(s) ignored (listed at the end)." if ignored else ""))
    findings = _findings(cmp, pts)
    sections = [
        ("Summary", [header, "Differences are dynamic - static, paired by run (same grid point, "
                     "seed and static plan); intervals are 95 % t-intervals over the n pairs. "
                     "Lower is better for every metric."]),
        ("Differences whose 95 % interval excludes zero (or that are the same in every pair)",
         findings or ["None: no difference between the modes is resolved at this n."]),
        ("Static vs dynamic per grid point", [("img", "comparison"), ("img", "differences"),
                                              ("table", cmp)]),
        ("Buses needed for zero stranded buses and zero cancelled trips",
         ["Smallest regular fleet size of the grid at which every run (all seeds) of the mode had "
          "no stranded bus and no cancelled trip ('not reached': none of the sizes tried).",
          ("table", need)]),
        ("ECP prediction error (WAPE) against traffic",
         [f"Mean over runs of each run's mean trip WAPE; the seed paper reports "
          f"{PAPER_WAPE_PERCENT} % on six rural trips.", ("img", "wape"), ("table", wape)]),
    ]
    if not pred.empty:
        resolved = pred[pred["verdict"].str.startswith("variant")]
        sections.append((
            "What the prediction mode changes in the dynamic dispatcher's day",
            ["Each prediction variant (mode, plan_on, probe speeds) against the paper mode planned "
             "on its point prediction without probe speeds; differences are variant - baseline, "
             "paired by seed at the same grid point, 95 % t-intervals over the n pairs. Lower is "
             "better for every metric."]
            + [_prediction_finding(r, [c for c in pred.columns[:pred.columns.get_loc("metric")]
                                       if c not in PREDICTION_AXES],
                                   [c for c in PREDICTION_AXES if c in pred.columns])
               for _, r in resolved.iterrows()]
            + [("table", pred)]))
    if failures:
        sections.append(("Failed runs", [("table", pd.DataFrame(
            [{"run_id": f["run_id"], "error": f["error"]} for f in failures]))]))
    if ignored:
        sections.append(("Ignored run files (unreadable: truncated or not a run file)", [("table", pd.DataFrame(
            [{"file": str(p.relative_to(results)), "reason": why} for p, why in ignored]))]))
    if per_run is not None:
        sections.append(("Means per grid point and mode", [("table", per_run)]))
    return sections


def _render_md(out: Path, title: str, sections: list, pngs: dict) -> Path:
    parts = [f"# Sweep report: {title}"]
    for heading, items in sections:
        parts.append(f"\n## {heading}\n")
        for it in items:
            if isinstance(it, str):
                parts.append(("- " if heading.startswith("Differences") else "") + it + "\n")
            elif it[0] == "img":
                parts.append(f"![{it[1]}]({pngs[it[1]].name})\n")
            else:
                parts.append(_md_table(it[1]) + "\n")
    doc = out / "report.md"
    doc.write_text("\n".join(parts))
    return doc


def _render_html(out: Path, title: str, sections: list, pngs: dict) -> Path:
    """One self-contained page: the figures embedded as base64 PNGs."""
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Sweep report: "
             f"{html.escape(title)}</title><style>"
             "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;"
             "font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%}</style>"
             f"</head><body><h1>Sweep report: {html.escape(title)}</h1>"]
    for heading, items in sections:
        parts.append(f"<h2>{html.escape(heading)}</h2>")
        for it in items:
            if isinstance(it, str):
                parts.append(f"<p>{html.escape(it)}</p>")
            elif it[0] == "img":
                data = base64.b64encode(pngs[it[1]].read_bytes()).decode()
                parts.append(f"<img alt='{it[1]}' src='data:image/png;base64,{data}'>")
            else:
                parts.append(_html_table(it[1]))
    parts.append("</body></html>")
    doc = out / "report.html"
    doc.write_text("\n".join(parts))
    return doc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenarios.report", description=__doc__.splitlines()[0],
                                 formatter_class=HelpFormatter,
                                 epilog="exit status: 0 ok, 2 bad input, 1 a bug")
    ap.add_argument("dir", type=Path, help="a sweep's results directory (python -m scenarios.sweep --out)")
    ap.add_argument("--format", choices=("html", "md"), default="html",
                    help="html: one self-contained file; md: Markdown with the PNGs beside it")
    args = ap.parse_args(argv)

    def body() -> int:
        print(build_report(args.dir, args.format))
        return EXIT_OK

    return run_cli(body)


if __name__ == "__main__":
    raise SystemExit(main())
