"""The run figures (scheduler.plots) from a real replayed day with cancelled trips.

The synthetic instance (2 lines, 06:00-09:00 every 15 min, 3 buses for 48 trips) is replayed
by both real dispatchers; the figures are drawn from their tables and checked for what a
reader relies on: the files, both modes on the same rows and time axis, cancelled trips drawn.
"""
from __future__ import annotations

import matplotlib.legend
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from PIL import Image

from scheduler.dynamic import DynamicDispatcher
from scheduler.plan import StaticPlanConfig
from scheduler.plots import (MAX_LEGEND_BUSES, UNASSIGNED, _bus_rows, plot_run, run_title, soc_figure,
                             time_range_s)
from scheduler.replay import replay
from scheduler.static_dispatch import StaticDispatcher
from scheduler.static_plan import plan_static
from scheduler.synthetic import synthetic_instance


@pytest.fixture(scope="module")
def day():
    inst = synthetic_instance(n_lines=2, start_s=6 * 3600, end_s=9 * 3600, headway_s=900, n_buses=3)
    plan = plan_static(inst, StaticPlanConfig(), "milp")
    runs = [replay(inst, d, seed=1, traffic="heavy") for d in (StaticDispatcher(plan, inst),
                                                               DynamicDispatcher(inst, plan))]
    cat = lambda name: pd.concat([getattr(r, name) for r in runs], ignore_index=True)  # noqa: E731
    return cat("per_trip"), cat("soc_series"), cat("charging")


def test_plot_run_writes_every_figure_on_shared_axes(day, tmp_path):
    trips, soc, charging = day
    assert (trips["status"] == "cancelled").sum() > 0  # the case the old Gantt did not draw
    paths = plot_run(tmp_path, trips, soc, charging, title=run_title("synthetic", "heavy", 1), reserve_soc=0.2)
    names = sorted(p.name for p in paths)
    assert names == ["comparison.png", "gantt_dynamic.png", "gantt_static.png", "soc_dynamic.png", "soc_static.png"]
    sizes = {p.name: Image.open(p).size for p in paths}
    assert sizes["gantt_static.png"] == sizes["gantt_dynamic.png"]  # same rows: same height
    rows = _bus_rows(trips, charging, soc)
    unassigned = trips[(trips["status"] == "cancelled") & trips["bus_id"].isna()]
    assert (UNASSIGNED in rows) == (not unassigned.empty)
    lo, hi = time_range_s(trips, soc, charging)
    assert lo <= trips["planned_departure_s"].min() and hi >= trips["planned_arrival_s"].max()


def test_comparison_counts_every_status(day):
    """The bars of comparison.png add up to the planned trips: a trip SUMO teleported
    (``not_served``) is a bar of its own, not silently missing."""
    from scheduler.plots import _counts

    trips = day[0]
    t = trips[trips["mode"] == trips["mode"].iloc[0]].copy()
    t.loc[t.index[t["status"] == "served"][:2], "status"] = "not_served"
    c = _counts(t)
    assert c["not served"] == 2
    assert c["served"] + c["cancelled"] + c["stranded"] + c["not served"] == len(t)
    # late departures count served trips only, as summary.json does: a late trip SUMO then
    # teleported is not a late departure of the day (found on the whole Helsinki day: 295 vs 288)
    t["departure_delay_s"] = 0.0
    t.loc[t.index[t["status"] == "not_served"], "departure_delay_s"] = 600.0
    t.loc[t.index[t["status"] == "served"][:1], "departure_delay_s"] = 600.0
    assert _counts(t)["late > 1 min"] == _counts(t)["late > 3 min"] == 1


# ------------------------------------------------------------------ a whole service day
def _label_overlaps(fig) -> list[tuple[str, str]]:
    """Pairs of neighbouring visible x tick labels whose drawn boxes overlap, on every axes."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    bad = []
    for ax in fig.axes:
        lo, hi = ax.get_xlim()
        labels = [t for t, x in zip(ax.get_xticklabels(), ax.get_xticks())
                  if lo <= x <= hi and t.get_visible() and t.get_text()]
        boxes = [t.get_window_extent(renderer) for t in labels]
        bad += [(a.get_text(), b.get_text()) for (a, ba), (b, bb) in
                zip(zip(labels, boxes), zip(labels[1:], boxes[1:])) if ba.overlaps(bb)]
    return bad


@pytest.fixture(scope="module")
def whole_day():
    """05:00-26:00, the Helsinki starter scenario's service day, on 15 buses (its fleet), static."""
    inst = synthetic_instance(n_lines=2, start_s=5 * 3600, end_s=26 * 3600, headway_s=2400, n_buses=13,
                              n_spares=2)
    plan = plan_static(inst, StaticPlanConfig(), "heuristic")
    run = replay(inst, StaticDispatcher(plan, inst), seed=1)  # one mode: the axes are what is checked
    return run.per_trip, run.soc_series, run.charging


def test_whole_day_time_axis_labels_do_not_collide(whole_day):
    """Over 21 hours the half-hour ticks of a morning gave 43 labels running into each other;
    the tick step now grows with the span and the figure widens, labels stay HH:MM."""
    import matplotlib.pyplot as plt

    from scheduler.plots import figure_width_in, gantt_figure, soc_figure, tick_step_s

    trips, soc, charging = whole_day
    x_range = time_range_s(trips, soc, charging)
    assert x_range[1] - x_range[0] > 20 * 3600
    assert tick_step_s(3.5 * 3600) == 900.0  # a morning keeps its quarter hours
    assert tick_step_s(x_range[1] - x_range[0]) == 7200.0
    assert figure_width_in(x_range) > figure_width_in((6 * 3600, 9.5 * 3600)) == 12.0
    for fig in (soc_figure(soc, 0.2, trips=trips, charging=charging, x_range_s=x_range),
                gantt_figure(trips, charging, x_range_s=x_range)):
        try:
            assert _label_overlaps(fig) == []
            texts = [t.get_text() for ax in fig.axes for t in ax.get_xticklabels() if t.get_text()]
            assert "24:00" in texts and all(len(t) == 5 and t[2] == ":" for t in texts)
        finally:
            plt.close(fig)


def test_soc_legends_of_a_large_fleet_do_not_overlap(whole_day):
    """15 buses in one legend column ran into the marks' legend below it (Helsinki's fleet); in
    two columns the legend must still fit on the page."""
    import matplotlib.pyplot as plt

    from scheduler.plots import soc_figure

    trips, soc, charging = whole_day
    assert soc["bus_id"].nunique() >= 13
    fig = soc_figure(soc, 0.2, trips=trips)
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        ax = fig.axes[0]
        legends = [a for a in ax.get_children() if isinstance(a, matplotlib.legend.Legend)]
        assert len(legends) == 2
        a, b = (lg.get_window_extent(renderer) for lg in legends)
        assert not a.overlaps(b)
        page = fig.bbox  # and both are on the page, not cut off at its right edge
        assert all(page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1
                   for box in (a, b)), (a, b, page)
    finally:
        plt.close(fig)


def test_gantt_draws_the_deadheads_driven(day):
    import matplotlib.colors as mcolors
    import matplotlib.pyplot as plt

    from scheduler.plots import DEADHEAD_COLOR, gantt_figure

    trips, _, charging = day
    t = trips[trips["mode"] == trips["mode"].iloc[0]]
    bus = t["bus_id"].dropna().iloc[0]
    first = float(t.loc[t["bus_id"] == bus, "actual_departure_s"].min())
    dh = pd.DataFrame({"bus_id": [bus, bus], "departure_s": [first - 400.0, first + 5000.0],
                       "arrival_s": [first - 100.0, first + 5300.0], "mode": t["mode"].iloc[0]})
    grey = mcolors.to_rgba(DEADHEAD_COLOR)

    def bars(fig):
        return [p for p in fig.axes[0].patches if mcolors.to_rgba(p.get_facecolor()) == grey]

    fig = gantt_figure(t, charging, deadheads=dh)
    drawn = bars(fig)
    assert len(drawn) == 2 and sorted(p.get_width() for p in drawn) == [300.0, 300.0]
    assert "deadhead (empty, in SUMO)" in [x.get_text() for x in fig.axes[0].get_legend().get_texts()]
    plt.close(fig)
    fig = gantt_figure(t, charging)  # no deadheads: no bars, no legend entry
    assert not bars(fig)
    assert "deadhead (empty, in SUMO)" not in [x.get_text() for x in fig.axes[0].get_legend().get_texts()]
    plt.close(fig)


def test_a_fleet_too_large_to_name_gets_no_bus_legend_and_its_legend_stays_on_the_page():
    """226 buses (benchmarks/full_day.py's day) made the bus legend wider than any page, and
    subplots_adjust raised; above MAX_LEGEND_BUSES only the marks' legend is drawn."""
    times = np.arange(5 * 3600.0, 7 * 3600.0, 900.0)
    soc = pd.DataFrame([dict(mode="static", bus_id=f"bus_{b:03d}", time_s=t, soc=0.9, state="parked")
                        for b in range(MAX_LEGEND_BUSES + 1) for t in times])
    fig = soc_figure(soc, 0.3)
    legends = [a for ax in fig.axes for a in ax.get_children() if isinstance(a, matplotlib.legend.Legend)]
    assert len(legends) == 1 and legends[0].get_title().get_text() == ""
    fig.canvas.draw()
    assert legends[0].get_window_extent(fig.canvas.get_renderer()).x1 <= fig.bbox.x1
    plt.close(fig)
