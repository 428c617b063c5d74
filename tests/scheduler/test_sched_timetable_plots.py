import pandas as pd
import pytest

from ecp.errors import InputError
from scheduler.dynamic import DynamicDispatcher
from scheduler.plan import StaticPlanConfig
from scheduler.plots import plot_gantt, plot_soc
from scheduler.replay import replay
from scheduler.static_dispatch import StaticDispatcher
from scheduler.static_plan import plan_static
from scheduler.synthetic import synthetic_instance
from scheduler.timetable import HeadwayBand, LineSpec, timetable_from_headways, timetable_from_trips


def test_headway_bands_by_hand():
    ln = LineSpec("7", "A", "B", (HeadwayBand(0, 3600, 1200), HeadwayBand(3600, 5400, 600)), 1500, 9000, 5e7)
    tt = timetable_from_headways([ln])
    deps = sorted(t.departure_s for t in tt.trips if t.direction == 0)
    assert deps == [0, 1200, 2400, 3600, 4200, 4800]
    assert len(tt) == 12 and all(t.arrival_s - t.departure_s == 1500 for t in tt.trips)
    assert {t.origin for t in tt.trips if t.direction == 1} == {"B"}


def test_trips_table_import_and_missing_column():
    df = pd.DataFrame(dict(trip_id=["a", "b"], route_id=["r", "r"], direction_id=[0, 1],
                           departure_time_s=[100, 50], arrival_time_s=[900, 800], first_stop_id=["s1", "s2"],
                           last_stop_id=["s2", "s1"]))
    tt = timetable_from_trips(df, lambda r: 5000.0, lambda r: 2e7, terminal_of={"s1": "A", "s2": "B"}.get)
    assert [t.trip_id for t in tt.trips] == ["b", "a"]
    assert tt.trip("a").origin == "A"
    with pytest.raises(InputError, match="last_stop_id"):
        timetable_from_trips(df.drop(columns="last_stop_id"), lambda r: 1.0, lambda r: 1.0)


def test_plots_write_png(tmp_path):
    inst = synthetic_instance(n_lines=1, start_s=6 * 3600, end_s=9 * 3600, headway_s=1200, n_buses=6)
    plan = plan_static(inst, StaticPlanConfig(), "milp")
    runs = [replay(inst, d, seed=1, traffic="normal") for d in (StaticDispatcher(plan, inst), DynamicDispatcher(inst, plan))]
    soc = pd.concat([r.soc_series for r in runs])
    p1 = plot_soc(soc, tmp_path / "soc.png", reserve_soc=0.2)
    p2 = plot_gantt(pd.concat([r.per_trip for r in runs]), pd.concat([r.charging for r in runs]), tmp_path / "g.png")
    for p in (p1, p2):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000
