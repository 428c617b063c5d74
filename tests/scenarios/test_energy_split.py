"""Where a day's energy goes (scenarios.energy_split): the pairing by hand, a real two-mode sweep's
files, and bad input."""
from __future__ import annotations

import pandas as pd
import pyarrow.parquet as pq
import pytest

from scenarios.energy_split import TRIP_TRUTH, main, matched_trips, paired_table, run_rows
from scenarios.sweep import main as sweep_main
from scenarios.sweep import read_results

DAY = """
[sweep]
name = "split"
base = "default"
seeds = [1, 2]
until = "06:20"
modes = ["static", "dynamic"]

[grid]
traffic = ["light"]

[set]
"outputs.trace_every_s" = 30.0
"planning.energy_source" = "ecp"  # no planning history: one SUMO day per mode
"""


def _served(rows):
    cols = ["sweep", "variant", "fleet_buses", "seed", "policy", "trip_id", *TRIP_TRUTH]
    return pd.DataFrame(rows, columns=cols)


def test_matched_trips_count_only_the_trips_both_sides_served():
    t = _served([("s", "", 5, 1, "static", "a", 10.0, 4.0, 6.0, 0.2, 18.0),
                 ("s", "", 5, 1, "static", "b", 12.0, 5.0, 7.0, 0.3, 10.0),
                 ("s", "", 5, 1, "dynamic", "a", 11.0, 4.0, 7.0, 0.25, 14.0),
                 ("s", "", 5, 1, "dynamic", "c", 30.0, 9.0, 21.0, 0.9, -10.0)])  # c: the dispatcher's only
    m = matched_trips(t).iloc[0]
    assert (m.policy, m.matched_trips) == ("dynamic", 1)
    assert m.matched_trips_battery_kwh == pytest.approx(1.0) and m.matched_trips_aux_kwh == pytest.approx(1.0)
    assert m.matched_trips_traction_kwh == 0.0 and m.matched_cabin_at_departure_c == pytest.approx(-4.0)


def test_the_paired_difference_is_per_seed():
    runs = pd.DataFrame({"sweep": "s", "variant": "", "fleet_buses": 5, "seed": [1, 1, 2, 2, 3],
                         "policy": ["static", "dynamic"] * 2 + ["static"],
                         "net_charging_cost_eur": [100.0, 103.0, 90.0, 95.0, 50.0]})
    row = paired_table(runs, pd.DataFrame()).set_index("quantity").loc["net_charging_cost_eur"]
    # seed 3 has no dispatcher day: not paired
    assert (row.n, row.diff_mean, row.seeds_higher) == (2, 4.0, 2)
    assert row.static_mean == 95.0 and row.policy_mean == 99.0
    assert row.diff_ci95 == pytest.approx(12.706 * 2 ** 0.5 / 2 ** 0.5, rel=1e-3)  # t(0.975, 1) x sd / sqrt(n), sd of 3, 5


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("split")
    (tmp / "day.toml").write_text(DAY)
    assert sweep_main([str(tmp / "day.toml"), "--out", str(tmp / "out"), "--workers", "2"]) == 0
    return tmp / "out"


@pytest.mark.sumo
def test_a_real_sweeps_split_and_pairs(swept, tmp_path, capsys):
    prefix = tmp_path / "r"
    assert main([str(swept), "--out", str(prefix)]) == 0
    runs, table = pd.read_csv(f"{prefix}_runs.csv"), pd.read_csv(f"{prefix}_paired.csv")
    summary, trips, _ = read_results(swept)
    assert len(runs) == 4 and set(runs.policy) == {"static", "dynamic"}
    served = trips[trips.status == "served"]
    for (seed, mode), t in served.groupby(["seed", "mode"]):
        r = runs[(runs.seed == seed) & (runs.policy == mode)].iloc[0]
        assert r.trips_battery_kwh == pytest.approx(t.energy_battery_true_kwh.sum())
        assert r.trips_battery_kwh == pytest.approx(r.trips_traction_kwh + r.trips_aux_kwh)
        assert r.trips_aux_kwh > 0 and r.energy_aux_plugged_kwh >= 0 and r.energy_battery_loss_kwh > 0
        # the valuation term is small next to what the packs gave: the stored energy at SOC x
        # nominal capacity and the chemistry agree within a few per cent
        assert abs(r.energy_soc_valuation_kwh) < 0.05 * (r.energy_driven_kwh + r.energy_parked_kwh
                                                         + r.energy_charged_kwh)
    net = summary.pivot_table(index="seed", columns="mode", values="net_charging_cost_eur")
    row = table.set_index("quantity").loc["net_charging_cost_eur"]
    assert row.n == 2 and row.diff_mean == pytest.approx((net.dynamic - net.static).mean())
    both = served.pivot_table(index=["seed", "trip_id"], columns="mode", values="energy_aux_true_kwh").dropna()
    assert table.set_index("quantity").loc["matched_trips_aux_kwh", "diff_mean"] == pytest.approx(
        (both.dynamic - both.static).groupby(level=0).sum().mean())
    assert "dynamic - static, traffic=light, fleet.buses" in capsys.readouterr().out


@pytest.mark.sumo
def test_a_run_without_the_split_is_bad_input(swept, tmp_path, capsys):
    runs = tmp_path / "old" / "runs"
    runs.mkdir(parents=True)
    src = sorted((swept / "runs").glob("*.parquet"))[0]
    table = pq.read_table(src)
    pq.write_table(table.drop_columns(["energy_aux_true_kwh", "cabin_at_departure_c"]), runs / src.name)
    assert main([str(tmp_path / "old")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lack energy_aux_true_kwh, cabin_at_departure_c" in err[0]


@pytest.mark.parametrize("args, problem", [(["{tmp}/nowhere"], "not a directory"), (["{tmp}"], "no finished runs")])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, problem):
    assert main([a.format(tmp=tmp_path) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and problem in err[0]
