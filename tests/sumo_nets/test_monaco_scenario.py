"""scenarios/monaco.toml on the built Monaco network: loads, plans, and one trip runs in SUMO."""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_nets import monaco

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(
    not monaco.data_available(),
    reason=f"needs {monaco.most_data_dir()} (MoST Monaco OSM extracts; public original {monaco.MOST_ORIGIN})")


@pytest.fixture(scope="module")
def scenario():
    from scenarios.config import load_scenario

    # planned on the ECP: the default planning history would add three SUMO days of Monaco
    return load_scenario(REPO / "scenarios" / "monaco.toml").replace(**{"planning.energy_source": "ecp"})


def test_plan_needs_the_fleet_the_file_names(scenario):
    from scenarios.app import prepare

    prep = prepare(scenario)
    instance, plan = prep.instance, prep.plan
    trips = instance.timetable.trips
    assert len(trips) == 28  # 3 + 8 + 3 departures per line, counted from the headway bands
    assert {t.origin for t in trips} == {"stop1690213023"} == {t.destination for t in trips}
    assert plan.fleet_size == scenario.fleet.buses == plan.lower_bound.overlap


def test_first_trip_runs_end_to_end(scenario, tmp_path):
    from scenarios.app import run_scenario

    summaries, trips, _, _ = run_scenario(scenario, tmp_path, modes=("static",), until="06:01")
    s = summaries[0]
    assert s["trips_planned"] == s["trips_served"] == 1 and s["stranded_buses"] == 0
    assert 5.0 < s["energy_driven_kwh"] < 40.0  # an 11.8 km hilly round trip
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "trips.parquet").is_file()


def test_monaco_day_is_the_morning_lines_over_a_whole_service_day(scenario):
    """scenarios/monaco_day.toml: the same two lines and network as the morning, 05:30-24:00
    with headways that change through the day, and a fleet no smaller than the trips' overlap
    bound (the plan needs exactly that many; the full-day run is measured in docs/importer.md)."""
    import numpy as np

    from scenarios.config import load_scenario
    from scenarios.wiring import wire
    from scheduler.bounds import overlap_bound
    from scheduler.timetable import LineSpec, timetable_from_headways

    day = load_scenario(REPO / "scenarios" / "monaco_day.toml")
    w, morning = wire(day), wire(scenario)
    assert w.network == morning.network == "monaco"
    assert [ln.line_id for ln in w.timetable.lines] == [ln.line_id for ln in morning.timetable.lines] == ["4", "6"]
    assert (w.timetable.service_start_s, w.timetable.service_end_s) == (5.5 * 3600, 24 * 3600)
    specs = [LineSpec(ln.line_id, "T", "T", ln.bands, ln.running_time_s, 1.0, 1.0) for ln in w.timetable.lines]
    trips = [t for t in timetable_from_headways(specs).trips if t.direction == 0 and w.timetable.keeps(t.departure_s)]
    for line_id, first in (("4", "05:30"), ("6", "05:35")):
        dep = np.sort([t.departure_s for t in trips if t.line_id == line_id])
        assert len(dep) == 71
        assert dep[0] == int(first[:2]) * 3600 + int(first[3:]) * 60 and dep[-1] < 24 * 3600
        assert set(np.round(np.diff(dep) / 60).astype(int)) >= {12, 15, 20, 30}  # peaks, day, evening, late
    dep = np.array([t.departure_s for t in trips])
    arr = np.array([t.arrival_s for t in trips])
    assert day.fleet.buses == overlap_bound(dep, arr, w.fleet.min_turnaround_s) == 9
    assert day.fleet.spares >= 1
