"""PNG plots of a replayed day: SOC of every bus, and a Gantt chart of trips and charging per mode."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def plot_soc(soc_series: pd.DataFrame, path: str | Path, reserve_soc: float | None = None) -> Path:
    """One line per bus (and one panel per mode) of SOC [-] over the day [h]."""
    modes = sorted(soc_series["mode"].unique())
    fig, axes = plt.subplots(len(modes), 1, figsize=(10, 3.2 * len(modes)), sharex=True, squeeze=False)
    for ax, mode in zip(axes[:, 0], modes):
        for bus, g in soc_series[soc_series["mode"] == mode].groupby("bus_id"):
            ax.plot(g["time_s"] / 3600.0, g["soc"], lw=0.8)
        if reserve_soc is not None:
            ax.axhline(reserve_soc, color="k", ls="--", lw=0.8, label="reserve")
            ax.legend(loc="lower left")
        ax.set_ylabel("SOC [-]")
        ax.set_ylim(0, 1)
        ax.set_title(f"{mode}: SOC of every bus")
    axes[-1, 0].set_xlabel("time of day [h]")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_gantt(per_trip: pd.DataFrame, charging: pd.DataFrame, path: str | Path) -> Path:
    """Bars of served trips (blue, red when stranded) and charging sessions (green) per bus and mode."""
    modes = sorted(per_trip["mode"].unique())
    fig, axes = plt.subplots(len(modes), 1, figsize=(12, 0.25 * per_trip["bus_id"].nunique() * len(modes) + 2),
                             squeeze=False)
    for ax, mode in zip(axes[:, 0], modes):
        pt = per_trip[(per_trip["mode"] == mode) & per_trip["bus_id"].notna()]
        ch = charging[charging["mode"] == mode]
        buses = sorted(set(pt["bus_id"]) | set(ch["bus_id"]))
        row = {b: k for k, b in enumerate(buses)}
        for _, r in pt.iterrows():
            end = r["actual_arrival_s"] if pd.notna(r["actual_arrival_s"]) else r["planned_arrival_s"]
            color = "tab:blue" if r["status"] == "served" else "tab:red"
            ax.barh(row[r["bus_id"]], (end - r["actual_departure_s"]) / 3600.0, left=r["actual_departure_s"] / 3600.0,
                    color=color, height=0.6)
        for _, r in ch.iterrows():
            ax.barh(row[r["bus_id"]], (r["end_s"] - r["start_s"]) / 3600.0, left=r["start_s"] / 3600.0,
                    color="tab:green", height=0.35)
        ax.set_yticks(range(len(buses)), buses, fontsize=6)
        ax.set_title(f"{mode}: trips (blue), charging (green), stranded (red)")
        ax.set_xlabel("time of day [h]")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
