"""The side-by-side table of several evaluations, on a hand-made trips table."""
import pandas as pd
import pytest

from scenarios.evaluate_tables import main, row_of


def _trips():
    return pd.DataFrame(dict(
        finished=[True, True, False], wape_percent=[10.0, 20.0, 5.0], traffic="none",
        run=["none-s1-ablate-driver", "none-s2-ablate-driver", "none-s3-ablate-driver"],
        seed=[1, 2, 3], distance_km=[5.0, 5.0, 5.0], predicted_at_start_kwh=[3.0, 4.0, 1.0],
        energy_consumed_kwh=[4.0, 4.0, 4.0], energy_battery_true_kwh=[6.0, 7.0, 1.0],
        wape_paper_fitted_percent=[4.0, 6.0, 1.0], interval_covers_start=[1.0, 0.0, 1.0],
        p90_covers_start=[1.0, 1.0, 1.0], p90_coverage_points=[0.9, 0.8, 1.0]))


def test_a_row_counts_only_finished_trips():
    row = row_of(_trips(), "x", ("paper", "paper_fitted", "calibrated"))
    assert (row["trips"], row["seeds"], row["condition"]) == (2, 2, "ablate-driver")
    assert row["paper WAPE %"] == 15.0 and row["paper_fitted WAPE %"] == 5.0
    assert row["paper start error %"] == pytest.approx(-12.5)
    assert row["traction kWh/km"] == pytest.approx(0.8) and row["battery kWh/km"] == pytest.approx(1.3)
    assert row["calibrated P10-P90 cover start"] == 0.5
    assert row["calibrated P90 cover along"] == pytest.approx(0.85)


def test_a_missing_directory_is_one_line_exit_2(tmp_path, capsys):
    assert main([str(tmp_path / "nothing")]) == 2
    assert "no trips.parquet" in capsys.readouterr().err


def test_prints_markdown(tmp_path, capsys):
    _trips().to_parquet(tmp_path / "trips.parquet")
    assert main([f"{tmp_path}=mine", "--modes", "paper"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("| evaluation |") and out[2].startswith("| mine | none |")


def test_the_battery_columns_on_request():
    t = _trips().assign(wape_battery_calibrated_live_percent=[3.0, 5.0, 9.0],
                        battery_calibrated_live_p90_covers_start=[1.0, 0.0, 1.0],
                        battery_calibrated_live_p90_coverage_points=[1.0, 0.5, 0.0])
    assert "calibrated_live battery WAPE %" not in row_of(t, "x", ("calibrated_live",))
    row = row_of(t, "x", ("calibrated_live",), battery=True)
    assert row["calibrated_live battery WAPE %"] == 4.0
    assert row["calibrated_live battery P90 cover start"] == 0.5
    assert row["calibrated_live battery P90 cover along"] == 0.75
