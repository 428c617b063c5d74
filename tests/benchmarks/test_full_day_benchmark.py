"""benchmarks/full_day.py: its bad arguments (one line, exit 2) and a tiny real day in SUMO."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from tests._benchmarks import load_benchmark

full_day = load_benchmark("full_day")


@pytest.mark.parametrize("argv, names", [
    (["--frequency-scale", "0"], "--frequency-scale"),
    (["--frequency-scale", "nan"], "--frequency-scale"),
    (["--max-fleet", "0"], "--max-fleet"),
    (["--until", "25:99"], "--until"),
])
def test_a_bad_argument_is_one_line_naming_it_and_exit_2(argv, names, capsys):
    assert full_day.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("full_day: ") and names in err


def test_an_out_path_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("x")
    assert full_day.main(["--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err


def test_the_scaled_scenario_divides_every_headway():
    base = full_day.load_scenario(full_day.BASE_SCENARIO)
    scaled = full_day.scaled_scenario(base, 5.0, 300, 2, "none")
    for a, b in zip(base.lines, scaled.lines):
        assert [h.headway_s / 5.0 for h in a.headways] == [h.headway_s for h in b.headways]
    assert (scaled.fleet.buses, scaled.meta.seed, scaled.meta.traffic) == (300, 2, "none")


def test_driving_counts_peak_and_time_weighted_mean():
    trips = pd.DataFrame({"actual_departure_s": [0.0, 0.0, 50.0, float("nan")],
                          "actual_arrival_s": [100.0, 50.0, 100.0, float("nan")]})
    assert full_day.driving_counts(trips) == (2, 2.0)


@pytest.mark.sumo  # builds the network (from the cache) before the cut is checked
def test_an_until_before_the_first_departure_is_one_line_and_exit_2(capsys):
    assert full_day.main(["--frequency-scale", "1", "--until", "04:00"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--until" in err and "first departure" in err


@pytest.mark.sumo
def test_a_tiny_real_day_reports_every_number(tmp_path, capsys):
    # the base day's first three trips (05:00-05:06, no frequency scaling) in real SUMO
    out = tmp_path / "out"
    assert full_day.main(["--frequency-scale", "1", "--until", "05:06", "--out", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    static = report["per_mode"]["static"]
    assert (report["trips"], report["buses_planned"], static["trips_served"]) == (3, 3, 3)
    assert static["sumo_steps"] > 1800 and 0 < static["sumo_own_step_s"] < static["sumo_day_s"]
    assert report["peak_memory_mb"]["self"] > 100 and report["output_mb"] > 0
    assert (out / "summary.json").is_file() and (out / "trace_static.parquet").is_file()
    # bare SUMO drove the same day: every bus the co-simulation inserted, over the same steps
    assert static["bare_buses_inserted"] == 3 and static["bare_sumo_steps"] == static["sumo_steps"]
    assert 0 < static["bare_sumo_own_step_s"] <= static["bare_sumo_s"]
    assert 0 < static["bare_sumo_vehicles_mean"] <= 3 and 0 < static["sumo_vehicles_mean"] <= 3
    # the engine's passenger dwells replayed: bare SUMO drove the same day, step for step
    assert static["bare_dwells_replayed"] > 10 and static["bare_replay_refused"] == 0
    assert static["bare_steps_with_other_vehicle_count"] == 0
    assert static["ratio_to_bare_sumo"] == pytest.approx(static["sumo_day_s"] / static["bare_sumo_s"], rel=0.05, abs=0.01)


@pytest.mark.sumo
def test_bare_sumo_with_the_route_files_dwells_is_another_day(capsys):
    # the baseline before the replay: the same insertions, the route file's dwells; SUMO then
    # carries other vehicles at some steps, which the replayed baseline above never does
    assert full_day.main(["--frequency-scale", "1", "--until", "05:06", "--route-dwells",
                          "--bare-subscribed"]) == 0
    static = json.loads(capsys.readouterr().out)["per_mode"]["static"]
    assert static["bare_dwells"] == "the route file's" and static["bare_dwells_replayed"] == 0
    assert static["bare_steps_with_other_vehicle_count"] > 0
    # the subscription ablation ran too: a third drive of the day, timed
    assert 0 < static["bare_subscribed_own_step_s"] <= static["bare_subscribed_sumo_s"]
