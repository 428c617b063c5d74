"""The evaluation command through real SUMO: one level, one seed, one line, a short window."""
import pandas as pd
import pytest

from scenarios.evaluate import main

pytestmark = pytest.mark.sumo


def test_evaluate_writes_the_table_and_resumes(tmp_path, capsys):
    argv = ["--levels", "none", "--seeds", "1", "--lines", "X2", "--window-min", "5",
            "--history-seeds", "3", "--workers", "2", "--out", str(tmp_path)]
    assert main(argv) == 0
    table = pd.read_csv(tmp_path / "wape_by_level.csv")
    assert list(table["traffic"]) == ["none"] and int(table["trips"].iloc[0]) == 1
    row = table.iloc[0]
    assert 0 < row["wape_paper_mean_percent"] < 40 and 0 < row["baseline_wape_mean_percent"] < 40
    for mode in ("traffic_aware", "adaptive", "dwell_aux", "calibrated"):
        assert 0 < row[f"wape_{mode}_mean_percent"] < 40, mode
        assert 0 < row[f"wape_battery_{mode}_mean_percent"] < 60, mode
    assert row["aux_power_mean_kw"] > 5  # 0 C: the heating runs
    assert row["paper_wape_percent"] == 3.1
    for name in ("trips.parquet", "wape_by_level.png", "fig6_none.png", "fig7_none.png",
                 "runs/none-s1.parquet", "runs/none-h103.parquet", "runs/none-s1.trace.parquet",
                 "runs/none-s1.probe.parquet"):
        assert (tmp_path / name).stat().st_size > 0
    trips = pd.read_parquet(tmp_path / "trips.parquet")
    assert {"wape_percent", "pe_start_percent", "energy_per_km_kwh", "traffic", "seed",
            "baseline_wape_percent", "line_id", "bus_id", "wape_traffic_aware_percent",
            "wape_calibrated_percent"} <= set(trips.columns)
    assert len(trips) == 1  # the history runs (seeds 101-103) teach, they are not evaluated
    assert trips["wape_calibrated_percent"].notna().all()
    for variant in ("signals_only", "traffic_aware_live", "calibrated_live"):
        assert trips[f"wape_battery_{variant}_percent"].notna().all(), variant
    probe = pd.read_parquet(tmp_path / "runs/none-s1.probe.parquet")
    assert {"time_s", "edge_id", "speed_mps", "vehicles"} <= set(probe.columns)
    assert probe["time_s"].nunique() >= 10  # every 30 s of the run
    # three history trips, each scored by models of the other two runs: an interval at last
    assert int(trips["n_calibration_trips"].iloc[0]) == 3
    assert trips["p90_start_kwh"].iloc[0] > 0 and trips["p90_covers_start"].notna().all()
    # a second call finds the run on disk and recomputes the same table without SUMO
    capsys.readouterr()
    assert main(argv) == 0
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "wape_by_level.csv"), table)


def test_evaluate_against_sumos_mmpevem_truth(tmp_path, capsys):
    """``--plant mmpevem``: the same short run scored against SUMO's MMPEVEM, named by it."""
    argv = ["--levels", "none", "--seeds", "1", "--lines", "X2", "--window-min", "5",
            "--history-seeds", "0", "--workers", "1", "--plant", "mmpevem", "--out", str(tmp_path)]
    assert main(argv) == 0
    table = pd.read_csv(tmp_path / "wape_by_level.csv")
    assert list(table["plant_model"]) == ["mmpevem"] and int(table["trips"].iloc[0]) == 1
    assert 0 < table["wape_paper_mean_percent"].iloc[0] < 40
    trips = pd.read_parquet(tmp_path / "trips.parquet")
    assert list(trips["plant_model"]) == ["mmpevem"]
    assert 0.4 < trips["energy_per_km_kwh"].iloc[0] < 1.2
    assert (tmp_path / "runs/none-s1-mmpevem.parquet").exists()


@pytest.mark.parametrize("argv, message", [
    (["--plant", "oracle"], "--plant: unknown plant model 'oracle'"),
    (["--history-plant", "oracle"], "--history-plant: unknown plant model 'oracle'"),
    (["--history-ablate", "sun"], "--history-ablate: unknown source 'sun'"),
    (["--levels", "jam"], "--levels: unknown level 'jam'"),
    (["--lines", "X9"], "--lines: line 'X9' not in network 'adlershof'"),
    (["--network", "atlantis"], "atlantis"),
    (["--start", "7h"], "--start: expected HH:MM"),
    (["--ecp-loss-map", "dyno"], "--ecp-loss-map: unknown loss map 'dyno' (known: default, measured)"),
])
def test_bad_arguments(argv, message, tmp_path, capsys):
    assert main(argv + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
