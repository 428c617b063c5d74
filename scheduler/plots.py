"""PNG plots of a replayed day: a Gantt chart and the SOC of every bus per mode, and one
comparison figure of the modes side by side.

    plot_run(out, trips, soc, charging, title="...", reserve_soc=0.3)

writes ``gantt_<mode>.png``, ``soc_<mode>.png`` per mode and ``comparison.png``, every mode
on the same time axis and (Gantt) the same bus rows, so the figures compare at a glance.
Inputs are the run's tables with a ``mode`` column: trips (``trips.parquet``: trip_id,
line_id, bus_id, status, planned/actual departure and arrival [s], departure_delay_s,
soc_at_departure), SOC samples (``soc_<mode>.parquet``: bus_id, time_s, soc, state) and
charging sessions (``charging_<mode>.parquet``: bus_id, start_s, end_s, energy_kwh).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.legend

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import FuncFormatter, MultipleLocator  # noqa: E402

from ebus.glossary import S_PER_H, TripStatus  # noqa: E402

__all__ = ["figure_width_in", "gantt_figure", "plot_comparison", "plot_gantt", "plot_run", "plot_soc", "run_title", "soc_figure",
           "tick_step_s", "time_range_s"]

SERVED, CANCELLED, STRANDED = TripStatus.SERVED.value, TripStatus.CANCELLED.value, TripStatus.STRANDED.value
NOT_SERVED = TripStatus.NOT_SERVED.value  #: started but not driven to the end (SUMO teleported the bus)
CHARGING_COLOR = "tab:green"
DEADHEAD_COLOR = "0.2"  #: an empty bus driving between places
STRANDED_COLOR = "tab:red"
CANCELLED_COLOR = "0.55"
#: a late departure in the counts of the comparison figure [s] (the run summary's 1 and 3 min)
LATE_S = (60.0, 180.0)
UNASSIGNED = "no bus"  # the Gantt row of trips cancelled before any bus took them


def run_title(scenario: str, traffic: str, seed: int) -> str:
    """The part of every title that says which run this is."""
    return f"scenario {scenario}, traffic {traffic}, seed {seed}"


#: major tick steps of the time axis [s], the smallest that gives at most MAX_TICKS labels is used
TICK_STEPS_S = (900.0, 1800.0, 3600.0, 7200.0, 10800.0, 21600.0)
MAX_TICKS = 14
#: the comparison figure's SOC panels are about half as wide
COMPARISON_MAX_TICKS = 7
#: figure width [in]: WIDTH_IN up to WIDTH_SPAN_H of day, then WIDTH_PER_H more per hour, at most WIDTH_MAX_IN
WIDTH_IN, WIDTH_SPAN_H, WIDTH_PER_H, WIDTH_MAX_IN = 12.0, 8.0, 0.5, 22.0
#: rows of one column of the SOC plot's bus legend (more buses: more columns)
LEGEND_ROWS = 8
#: above this many buses the SOC plot names no bus: a legend of that many colours cannot be read
#: and, at 226 buses, was wider than any page (subplots_adjust raised "left cannot be >= right")
MAX_LEGEND_BUSES = 6 * LEGEND_ROWS


def tick_step_s(span_s: float, max_ticks: int = MAX_TICKS) -> float:
    """The major tick step [s] of a time axis ``span_s`` long: 15 min for a morning, 2 h for a
    whole service day, so the HH:MM labels never run into each other."""
    for step in TICK_STEPS_S:
        if span_s / step <= max_ticks:
            return step
    return TICK_STEPS_S[-1]


def figure_width_in(x_range_s: tuple[float, float] | None) -> float:
    """Width of a time-axis figure [in]: wider for a longer day, so a 10-minute trip stays a bar."""
    if x_range_s is None:
        return WIDTH_IN
    span_h = (x_range_s[1] - x_range_s[0]) / S_PER_H
    return float(min(WIDTH_MAX_IN, WIDTH_IN + max(0.0, span_h - WIDTH_SPAN_H) * WIDTH_PER_H))


def _hhmm(x: float, _=None) -> str:
    return f"{int(x // 3600):02d}:{int(x % 3600 // 60):02d}"


def _hhmm_axis(ax, x_range_s: tuple[float, float] | None, max_ticks: int = MAX_TICKS) -> None:
    ax.xaxis.set_major_formatter(FuncFormatter(_hhmm))
    if x_range_s is not None:
        step = tick_step_s(x_range_s[1] - x_range_s[0], max_ticks)
        ax.xaxis.set_major_locator(MultipleLocator(step))
        if step > S_PER_H:  # hour lines between the labels of a long day
            ax.xaxis.set_minor_locator(MultipleLocator(S_PER_H))
            ax.grid(axis="x", which="minor", alpha=0.12)
        ax.set_xlim(*x_range_s)
    ax.set_xlabel("time of day [HH:MM]")


def time_range_s(*frames: pd.DataFrame, pad_s: float = 300.0) -> tuple[float, float]:
    """One x range [s] covering every time column of the given tables (all modes), padded."""
    cols = ("time_s", "planned_departure_s", "actual_departure_s", "planned_arrival_s",
            "actual_arrival_s", "start_s", "end_s")
    values = [f[c].to_numpy(float) for f in frames if f is not None for c in cols if c in f.columns]
    v = np.concatenate(values) if values else np.array([0.0, S_PER_H])
    v = v[np.isfinite(v)]
    lo, hi = (float(v.min()), float(v.max())) if v.size else (0.0, S_PER_H)
    return lo - pad_s, hi + pad_s


def _bus_rows(trips: pd.DataFrame, charging: pd.DataFrame | None, soc: pd.DataFrame | None = None) -> list[str]:
    """Every bus of any mode, regular before spare, then a row for unassigned cancellations."""
    buses = set(trips["bus_id"].dropna())
    for f in (charging, soc):
        if f is not None and "bus_id" in f.columns:
            buses |= set(f["bus_id"].dropna())
    rows = sorted(buses, key=lambda b: (str(b).startswith("spare"), str(b)))
    if ((trips["status"] == CANCELLED) & trips["bus_id"].isna()).any():
        rows.append(UNASSIGNED)
    return rows


def _bus_palette(n: int) -> list:
    """n distinct colours without green, which marks charging."""
    tab10 = plt.get_cmap("tab10")
    base = [tab10(i) for i in (0, 1, 3, 4, 5, 6, 7, 8, 9)] + ["navy", "gold", "teal", "black"]
    if n <= len(base):
        return base[:n]
    more = plt.get_cmap("turbo")
    return base + [more(x) for x in np.linspace(0.05, 0.95, n - len(base))]


def _line_colors(trips: pd.DataFrame) -> dict[str, str]:
    lines = sorted(set(trips["line_id"].dropna())) if "line_id" in trips.columns else []
    cmap = plt.get_cmap("tab10")
    palette = [cmap(i) for i in (0, 1, 4, 9, 6, 8, 7, 5)]  # no green (charging), red (stranded), grey
    return {ln: palette[i % len(palette)] for i, ln in enumerate(lines)}


def plot_gantt(per_trip: pd.DataFrame, charging: pd.DataFrame, path: str | Path, *, title: str = "",
               x_range_s: tuple[float, float] | None = None, rows: list[str] | None = None,
               line_colors: dict | None = None, deadheads: pd.DataFrame | None = None) -> Path:
    """Trips (coloured by line, red when stranded, grey hatched when cancelled) and charging
    sessions (green, under the trip bars) per bus over the day, and the deadheads driven
    (``deadheads_<mode>.parquet``: dark grey, above the trip bars); one panel per mode.

    Pass the same ``x_range_s``, ``rows`` and ``line_colors`` for every mode (see
    :func:`plot_run`) so the modes' charts compare directly. Trips of one bus that follow
    each other without a gap are kept apart by a white edge.
    """
    fig = gantt_figure(per_trip, charging, title=title, x_range_s=x_range_s, rows=rows, line_colors=line_colors,
                       deadheads=deadheads)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def gantt_figure(per_trip: pd.DataFrame, charging: pd.DataFrame, *, title: str = "",
                 x_range_s: tuple[float, float] | None = None, rows: list[str] | None = None,
                 line_colors: dict | None = None, deadheads: pd.DataFrame | None = None):
    """The figure :func:`plot_gantt` saves (open; the caller closes it)."""
    modes = list(dict.fromkeys(per_trip["mode"]))
    rows = rows or _bus_rows(per_trip, charging)
    colors = line_colors or _line_colors(per_trip)
    x_range_s = x_range_s or time_range_s(per_trip, charging)
    fig, axes = plt.subplots(len(modes), 1, figsize=(figure_width_in(x_range_s), 0.42 * len(rows) * len(modes) + 1.8),
                             squeeze=False)
    for ax, mode in zip(axes[:, 0], modes):
        pt = per_trip[per_trip["mode"] == mode]
        ch = charging[charging["mode"] == mode] if "mode" in charging.columns else charging
        _gantt_panel(ax, pt, ch, {b: k for k, b in enumerate(rows)}, colors)
        if deadheads is not None and not deadheads.empty:
            dh = deadheads[deadheads["mode"] == mode] if "mode" in deadheads.columns else deadheads
            _deadhead_bars(ax, dh, {b: k for k, b in enumerate(rows)})
        ax.set_yticks(range(len(rows)), rows, fontsize=9)
        ax.set_ylim(len(rows) - 0.4, -0.6)
        ax.set_ylabel("bus")
        ax.grid(axis="x", alpha=0.3)
        _hhmm_axis(ax, x_range_s)
        n = pt["status"].value_counts()
        ax.set_title(f"{mode}: {int(n.get(SERVED, 0))} served, {int(n.get(NOT_SERVED, 0))} not served, "
                     f"{int(n.get(CANCELLED, 0))} cancelled, "
                     f"{int(n.get(STRANDED, 0))} stranded" + (f"\n{title}" if title else ""), fontsize=10)
    handles = [Patch(color=c, label=f"line {ln} (served)") for ln, c in colors.items()]
    handles += [Patch(facecolor="white", edgecolor=STRANDED_COLOR, hatch="///", label="stranded"),
                Patch(facecolor="white", edgecolor=CANCELLED_COLOR, hatch="xx", label="cancelled (planned time)"),
                Patch(facecolor="white", edgecolor="0.35", hatch="..", label="not served (teleported)"),
                Patch(color=CHARGING_COLOR, label="charging")]
    if deadheads is not None and not deadheads.empty:
        handles.append(Patch(color=DEADHEAD_COLOR, label="deadhead (empty, in SUMO)"))
    axes[0, 0].legend(handles=handles, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8,
                      frameon=False)
    fig.tight_layout()
    return fig


def _gantt_panel(ax, pt: pd.DataFrame, ch: pd.DataFrame, row: dict, colors: dict) -> None:
    for _, r in pt.iterrows():
        status = r["status"]
        y = row.get(r["bus_id"] if pd.notna(r["bus_id"]) else UNASSIGNED)
        if y is None:
            continue
        if status == CANCELLED or pd.isna(r["actual_departure_s"]):
            start, end = r["planned_departure_s"], r["planned_arrival_s"]
            ax.barh(y, end - start, left=start, height=0.55, facecolor="white", edgecolor=CANCELLED_COLOR,
                    hatch="xx", lw=1.0)
            continue
        start = r["actual_departure_s"]
        end = r["actual_arrival_s"] if pd.notna(r["actual_arrival_s"]) else r["planned_arrival_s"]
        if status == STRANDED:
            ax.barh(y, end - start, left=start, height=0.55, facecolor="white", edgecolor=STRANDED_COLOR,
                    hatch="///", lw=1.2)
        elif status == NOT_SERVED:
            ax.barh(y, end - start, left=start, height=0.55, facecolor="white", edgecolor="0.35",
                    hatch="..", lw=1.0)
        else:
            ax.barh(y, end - start, left=start, height=0.55, color=colors.get(r.get("line_id"), "tab:blue"),
                    edgecolor="white", lw=1.5)
    for _, r in ch.iterrows():
        if r["bus_id"] in row:
            ax.barh(row[r["bus_id"]] + 0.33, r["end_s"] - r["start_s"], left=r["start_s"], height=0.16,
                    color=CHARGING_COLOR)


def _deadhead_bars(ax, dh: pd.DataFrame, row: dict) -> None:
    for _, r in dh.iterrows():
        if r["bus_id"] in row:
            ax.barh(row[r["bus_id"]] - 0.33, r["arrival_s"] - r["departure_s"], left=r["departure_s"],
                    height=0.16, color=DEADHEAD_COLOR)


def plot_soc(soc_series: pd.DataFrame, path: str | Path, reserve_soc: float | None = None, *,
             trips: pd.DataFrame | None = None, charging: pd.DataFrame | None = None, title: str = "",
             x_range_s: tuple[float, float] | None = None) -> Path:
    """SOC [-] of every bus over the day, one labelled line per bus, one panel per mode.

    Marks: a triangle where a bus departs on a trip (at its SOC then), a thick green band
    under the line while it charges, a red cross at the bottom at the planned departure of a
    cancelled trip (and a black cross where a bus was stranded); the reserve as a dashed line.
    """
    fig = soc_figure(soc_series, reserve_soc, trips=trips, charging=charging, title=title, x_range_s=x_range_s)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def soc_figure(soc_series: pd.DataFrame, reserve_soc: float | None = None, *,
               trips: pd.DataFrame | None = None, charging: pd.DataFrame | None = None, title: str = "",
               x_range_s: tuple[float, float] | None = None):
    """The figure :func:`plot_soc` saves (open; the caller closes it)."""
    modes = list(dict.fromkeys(soc_series["mode"]))
    buses = sorted(set(soc_series["bus_id"]), key=lambda b: (str(b).startswith("spare"), str(b)))
    color = {b: c for b, c in zip(buses, _bus_palette(len(buses)))}
    x_range_s = x_range_s or time_range_s(soc_series, trips, charging, pad_s=120.0)
    fig, axes = plt.subplots(len(modes), 1, figsize=(figure_width_in(x_range_s), 4.2 * len(modes)), sharex=True,
                             squeeze=False)
    for ax, mode in zip(axes[:, 0], modes):
        s = soc_series[soc_series["mode"] == mode]
        for bus in buses:
            g = s[s["bus_id"] == bus].sort_values("time_s")
            if g.empty:
                continue
            ax.plot(g["time_s"], g["soc"], lw=1.2, color=color[bus], ls="--" if str(bus).startswith("spare") else "-",
                    label=bus)
            if "state" in g.columns:
                chg = g["soc"].where(g["state"] == "charging")
                ax.plot(g["time_s"], chg, lw=5, color=CHARGING_COLOR, alpha=0.35, solid_capstyle="butt")
        _soc_marks(ax, mode, trips, color)
        if reserve_soc is not None:
            ax.axhline(reserve_soc, color="k", ls=":", lw=1.0)
        ax.set_ylabel("state of charge [-]")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.set_title(f"{mode}: SOC of every bus" + (f" ({title})" if title else ""), fontsize=10)
        _hhmm_axis(ax, x_range_s)
        if len(buses) <= MAX_LEGEND_BUSES:
            bus_legend = ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False,
                                   title="bus (spares dashed)", title_fontsize=8,
                                   ncol=max(1, -(-len(buses) // LEGEND_ROWS)))
            ax.add_artist(bus_legend)
        ax.legend(handles=[Line2D([], [], marker="^", ls="", color="0.3", label="trip departs"),
                           Line2D([], [], lw=5, color=CHARGING_COLOR, alpha=0.35, label="charging"),
                           Line2D([], [], marker="x", ls="", color=STRANDED_COLOR, label="trip cancelled"),
                           Line2D([], [], marker="X", ls="", color="k", label="bus stranded"),
                           Line2D([], [], ls=":", color="k", label="reserve SOC"
                                  + (f" {reserve_soc:.2f}" if reserve_soc is not None else ""))],
                  loc="lower left", bbox_to_anchor=(1.005, 0.0), fontsize=8, frameon=False)
    fig.tight_layout()
    _legends_on_page(fig)
    return fig


def _legends_on_page(fig, pad: float = 0.005) -> None:
    """Narrow the axes until every legend right of them ends on the page (tight_layout does
    not count a legend added with ``add_artist``, and cut off a bus legend of two columns)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = [a for ax in fig.axes for a in ax.get_children() if isinstance(a, matplotlib.legend.Legend)]
    if not legends:
        return
    right = max(lg.get_window_extent(renderer).x1 for lg in legends)
    over = (right - fig.bbox.x1) / fig.bbox.width
    if over > -pad:
        fig.subplots_adjust(right=fig.subplotpars.right - over - pad)


def _soc_marks(ax, mode: str, trips: pd.DataFrame | None, color: dict) -> None:
    if trips is None or trips.empty:
        return
    t = trips[trips["mode"] == mode]
    dep = t[t["actual_departure_s"].notna() & t["bus_id"].isin(list(color))]
    if "soc_at_departure" in dep.columns:
        ax.scatter(dep["actual_departure_s"], dep["soc_at_departure"], marker="^", s=22, zorder=3,
                   c=[color[b] for b in dep["bus_id"]], edgecolors="k", linewidths=0.4)
    canc = t[t["status"] == CANCELLED]
    ax.scatter(canc["planned_departure_s"], np.full(len(canc), 0.03), marker="x", s=30, color=STRANDED_COLOR,
               zorder=3)
    strand = t[t["status"] == STRANDED]
    if "soc_at_arrival" in strand.columns:
        end = strand["actual_arrival_s"].fillna(strand["planned_arrival_s"])
        ax.scatter(end, strand["soc_at_arrival"].fillna(0.05), marker="X", s=40, color="k", zorder=4)


def plot_comparison(trips: pd.DataFrame, soc: pd.DataFrame, path: str | Path, *, title: str = "",
                    reserve_soc: float | None = None, x_range_s: tuple[float, float] | None = None) -> Path:
    """One figure per run: each mode's SOC band over the fleet (min to max, median line) side
    by side on the same axes, and the trip counts of the modes (served, cancelled, stranded,
    not served (started, but SUMO teleported the bus), departures late by more than 1 and 3 min) as grouped bars with their numbers."""
    modes = list(dict.fromkeys(trips["mode"]))
    x_range_s = x_range_s or time_range_s(soc, pad_s=120.0)
    fig = plt.figure(figsize=(15, 4.6))
    grid = fig.add_gridspec(1, len(modes) + 1, width_ratios=[1.0] * len(modes) + [0.9])
    first = None
    for k, mode in enumerate(modes):
        ax = fig.add_subplot(grid[0, k], sharey=first)
        first = first or ax
        s = soc[soc["mode"] == mode]
        band = s.groupby("time_s")["soc"].agg(["min", "median", "max"])
        ax.fill_between(band.index, band["min"], band["max"], color="tab:blue", alpha=0.25,
                        label="fleet min to max")
        ax.plot(band.index, band["median"], color="tab:blue", lw=1.5, label="fleet median")
        low = s.loc[s.groupby("time_s")["soc"].idxmin()]
        ax.plot(low["time_s"], low["soc"], color="tab:red", lw=0.8, ls="--", label="lowest bus")
        if reserve_soc is not None:
            ax.axhline(reserve_soc, color="k", ls=":", lw=1.0, label=f"reserve {reserve_soc:.2f}")
        ax.set_ylim(0, 1)
        ax.set_ylabel("state of charge [-]")
        ax.grid(alpha=0.3)
        ax.set_title(f"{mode}: SOC over the fleet ({s['bus_id'].nunique()} buses)", fontsize=10)
        _hhmm_axis(ax, x_range_s, max_ticks=COMPARISON_MAX_TICKS)
        ax.legend(loc="lower left", fontsize=7)
    ax = fig.add_subplot(grid[0, len(modes)])
    _count_bars(ax, trips, modes)
    fig.suptitle(f"static vs dynamic{': ' + title if title else ''}", fontsize=11)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _counts(t: pd.DataFrame) -> dict[str, int]:
    # late departures of served trips only, as the run summary counts them
    served = t["status"] == SERVED
    delay = (t.loc[served, "departure_delay_s"].to_numpy(float) if "departure_delay_s" in t.columns
             else np.zeros(int(served.sum())))
    return {"served": int((t["status"] == SERVED).sum()), "cancelled": int((t["status"] == CANCELLED).sum()),
            "stranded": int((t["status"] == STRANDED).sum()),
            "not served": int((t["status"] == NOT_SERVED).sum()),
            f"late > {LATE_S[0] / 60:g} min": int(np.nansum(delay > LATE_S[0])),
            f"late > {LATE_S[1] / 60:g} min": int(np.nansum(delay > LATE_S[1]))}


def _count_bars(ax, trips: pd.DataFrame, modes: list[str]) -> None:
    counts = {m: _counts(trips[trips["mode"] == m]) for m in modes}
    names = list(next(iter(counts.values())))
    x = np.arange(len(names))
    width = 0.8 / len(modes)
    for k, m in enumerate(modes):
        vals = [counts[m][n] for n in names]
        bars = ax.bar(x + (k - (len(modes) - 1) / 2) * width, vals, width, label=m)
        ax.bar_label(bars, fontsize=8, padding=1)
    ax.set_xticks(x, names, fontsize=8, rotation=20)
    ax.set_ylabel("trips [-]")
    top = max(max(c.values()) for c in counts.values())
    ax.set_ylim(0, max(top * 1.15, 1.0))
    ax.set_title(f"trips ({len(trips[trips['mode'] == modes[0]])} planned per mode)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")


def plot_run(out: str | Path, trips: pd.DataFrame, soc: pd.DataFrame, charging: pd.DataFrame, *,
             title: str = "", reserve_soc: float | None = None, deadheads: pd.DataFrame | None = None) -> list[Path]:
    """Every figure of a run into ``out``: ``gantt_<mode>.png``, ``soc_<mode>.png`` per mode
    (same time axis and bus rows for all modes) and ``comparison.png`` (when two or more modes).

    ``trips``, ``soc``, ``charging``: the run's tables of all modes, with a ``mode`` column.
    ``title``: :func:`run_title` (scenario, traffic, seed). ``deadheads``: the deadheads driven,
    all modes, with a ``mode`` column (None: none). Returns the paths written.
    """
    out = Path(out)
    x_range = time_range_s(trips, soc, charging)
    rows = _bus_rows(trips, charging, soc)
    colors = _line_colors(trips)
    paths = []
    for mode in dict.fromkeys(trips["mode"]):
        t, c, s = (f[f["mode"] == mode] for f in (trips, charging, soc))
        paths.append(plot_gantt(t, c, out / f"gantt_{mode}.png", title=title, x_range_s=x_range,
                                rows=rows, line_colors=colors, deadheads=deadheads))
        paths.append(plot_soc(s, out / f"soc_{mode}.png", reserve_soc, trips=t, charging=c, title=title,
                              x_range_s=x_range))
    if trips["mode"].nunique() > 1:
        paths.append(plot_comparison(trips, soc, out / "comparison.png", title=title,
                                     reserve_soc=reserve_soc, x_range_s=x_range))
    return paths
