"""The run figures (scheduler.plots) from a real replayed day with cancelled trips.

The synthetic instance (2 lines, 06:00-09:00 every 15 min, 3 buses for 48 trips) is replayed
by both real dispatchers; the figures are drawn from their tables and checked for what a
reader relies on: the files, both modes on the same rows and time axis, cancelled trips drawn.
"""
from __future__ import annotations

import pandas as pd
import pytest
from PIL import Image

from scheduler.dynamic import DynamicDispatcher
from scheduler.plan import StaticPlanConfig
from scheduler.plots import UNASSIGNED, _bus_rows, plot_run, run_title, time_range_s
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
