"""The paper's own conditions in SUMO as a regression test (issue 11 item 7): with the truth's
measured loss map, the paper mode lands inside the paper's WAPE range (Table II: 1.2-5.1 %).

One seed of the measured evaluation (``docs/sumotruth.md``): the three lines' departures in a
20 min window (6 trips), every signal green, SUMO's driver at Table I's 0.9 / 0.8 m/s^2, no
passengers, the testbed's regeneration limit off, the testbed plant as the truth and the ECP
given its map as a chassis dynamometer measures it (``--ecp-loss-map measured``)."""
import pandas as pd
import pytest

from scenarios.evaluate import main

pytestmark = pytest.mark.sumo

PAPER_WAPE_RANGE = (1.2, 5.1)
PAPER_CONDITIONS = ["--levels", "none", "--window-min", "20", "--headway-min", "10",
                    "--history-seeds", "0", "--ablate", "signals,driver,passengers,regen_limit"]


def test_paper_mode_inside_the_papers_range_on_the_testbed_truth_with_its_measured_map(tmp_path):
    argv = PAPER_CONDITIONS + ["--seeds", "1", "--plant", "testbed", "--ecp-loss-map", "measured",
                               "--workers", "1", "--out", str(tmp_path)]
    assert main(argv) == 0
    table = pd.read_csv(tmp_path / "wape_by_level.csv")
    row = table.iloc[0]
    assert (row["trips"], row["plant_model"], row["ecp_loss_map"]) == (6, "testbed", "measured")
    # measured: 2.78 % (the 3 seeds: 3.14 %); the default map: 5.85 % over 3 seeds
    assert PAPER_WAPE_RANGE[0] <= row["wape_paper_mean_percent"] <= PAPER_WAPE_RANGE[1]
    trips = pd.read_parquet(tmp_path / "trips.parquet")
    assert set(trips["ecp_loss_map"]) == {"measured"}
    assert trips["run"].str.endswith("-measured_map").all()
