"""The main job end to end through SUMO: a short morning of the default scenario, both modes."""
import json

import numpy as np
import pandas as pd
import pytest

from scheduler.metrics import SUMMARY_KEYS
from scheduler.run import main

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["--until", "06:20", "--out", str(out)]) == 0
    return out


def test_results_contract(out):
    summaries = json.loads((out / "summary.json").read_text())
    assert [s["mode"] for s in summaries] == ["static", "dynamic"]
    for s in summaries:
        assert set(SUMMARY_KEYS) <= set(s)
        assert s["seed"] == 1 and s["traffic"] == "light"
        assert s["trips_planned"] == 4  # X1 06:00, 06:15; X2 06:05; X3 06:00
        assert s["trips_served"] + s["trips_cancelled"] <= s["trips_planned"]
        assert 0.0 <= s["min_soc"] <= 1.0
        assert s["energy_driven_kwh"] > 0
        assert s["wape_mean_percent"] is not None and 0 < s["wape_mean_percent"] < 40
    scenario = json.loads((out / "scenario.json").read_text())
    assert scenario["seed"] == 1 and scenario["scenario"]["meta"]["network"] == "adlershof"
    for name in ("soc_static.png", "gantt_static.png", "soc_dynamic.png", "gantt_dynamic.png"):
        assert (out / name).stat().st_size > 1000


def test_trip_table_and_the_bus_that_serves_is_the_bus_that_drives(out):
    trips = pd.read_parquet(out / "trips.parquet")
    assert set(trips["mode"]) == {"static", "dynamic"} and len(trips) == 8
    for mode in ("static", "dynamic"):
        ecp = pd.read_parquet(out / f"ecp_trips_{mode}.parquet")
        served = trips[(trips["mode"] == mode) & (trips["status"] == "served")]
        drove = dict(zip(ecp["trip_id"], ecp["bus_id"]))
        assert len(served) >= 1
        for row in served.itertuples():
            assert drove[row.trip_id] == row.bus_id  # SUMO drove it with that very bus
            assert row.actual_departure_s >= row.planned_departure_s - 1e-9
        # the trip energy the ledger booked is the battery energy the plant integrated
        assert np.all(served["actual_energy_kwh"] > served["traction_energy_measured_kwh"] * 0.99)


def test_trace_has_every_step_of_every_bus_on_a_trip(out):
    tr = pd.read_parquet(out / "trace_dynamic.parquet")
    assert {"time_s", "bus_id", "trip_id", "speed_mps", "energy_trip_j", "soc"} <= set(tr.columns)
    per_trip = tr.groupby("trip_id")["time_s"].agg(["min", "max", "count"])
    assert np.all(per_trip["count"] >= per_trip["max"] - per_trip["min"])  # 1 s sampling, no gaps


@pytest.mark.parametrize("argv, message", [
    (["--scenario", "missing.toml"], "missing.toml: file not found"),
    (["--traffic", "jam"], "traffic"),
    (["--until", "05:00"], "--until: 05:00 is before the first departure"),
    (["--until", "25:99"], "25:99"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    assert main(argv + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err


def test_malformed_scenario_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\nname = 'x'\nnetwork = 'adlershof'\nseed = 'a'\n")
    assert main(["--scenario", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.toml" in err and "seed" in err
