"""The main job end to end through SUMO: a short morning of the default scenario, both modes."""
import json

import numpy as np
import pandas as pd
import pytest

from scheduler.metrics import SUMMARY_KEYS
from scenarios.config import DEFAULT_PATH
from scheduler.run import main
from tests._scenarios import ecp_planned

pytestmark = pytest.mark.sumo


def layovers_s(trips: pd.DataFrame) -> np.ndarray:
    """Departure minus the same bus's previous arrival over the served trips of trips.parquet [s]."""
    served = trips[trips["status"] == "served"].sort_values("actual_departure_s")
    gaps = [g["actual_departure_s"].to_numpy()[1:] - g["actual_arrival_s"].to_numpy()[:-1]
            for _, g in served.groupby(["mode", "bus_id"])]
    return np.concatenate(gaps) if gaps else np.array([])


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    # the built-in day planned on the ECP: its default planning history would add three SUMO days
    # (the history in the main job is tests/scenarios/test_planning_history_job.py)
    ecp = out.parent / "default_ecp.toml"
    ecp.write_text(ecp_planned(DEFAULT_PATH.read_text()))
    assert main(["--scenario", str(ecp), "--until", "06:20", "--out", str(out)]) == 0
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


@pytest.mark.parametrize("mode, plan_on, until, probe", [("calibrated", "p90", "07:00", True),
                                                         ("adaptive", "point", "06:20", False)])
def test_the_dispatcher_runs_on_every_prediction_mode(mode, plan_on, until, probe, tmp_path):
    text = ecp_planned(DEFAULT_PATH.read_text()).replace('prediction_mode = "paper"', f'prediction_mode = "{mode}"')
    text = text.replace("probe_speeds = false", f"probe_speeds = {str(probe).lower()}")
    text = text.replace("[dynamic]\n", f'[dynamic]\nplan_on = "{plan_on}"\n')
    path = tmp_path / "modes.toml"
    path.write_text(text)
    assert main(["--scenario", str(path), "--mode", "dynamic", "--until", until,
                 "--out", str(tmp_path / "out")]) == 0
    (s,) = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["prediction_mode"] == mode and s["plan_on"] == plan_on and s["probe_speeds"] == probe
    assert (tmp_path / "out" / "probe_dynamic.parquet").exists() == probe
    trips = pd.read_parquet(tmp_path / "out" / "trips.parquet")
    served = trips[trips["status"] == "served"]
    assert served["predicted_battery_at_start_kwh"].notna().all()
    assert 0 <= s["battery_pe_start_mean_percent"] < 60
    # no served trip leaves less than the minimum turnaround after its bus arrived (from the outputs)
    gaps = layovers_s(trips)
    assert (gaps >= 5 * 60 - 1e-6).all() and s["layover_violations"] == 0
    if until == "07:00":  # 11 trips: some bus serves two, so the check above is not empty
        assert len(gaps) >= 1
    if mode == "calibrated":
        # 11 trips until 07:00: the P90 exists once three trips are done, for the later ones
        with_p90 = served[served["predicted_p90_at_start_kwh"].notna()]
        assert 1 <= s["p90_trips"] == len(with_p90) < len(served)
        assert (with_p90["predicted_p90_at_start_kwh"] >= 0.95 * with_p90["predicted_battery_at_start_kwh"]).all()
        assert 0.0 <= s["p90_coverage_start"] <= 1.0
    else:
        assert s["p90_trips"] == 0 and s["p90_coverage_start"] is None
