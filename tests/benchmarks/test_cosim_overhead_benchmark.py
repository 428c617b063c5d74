"""benchmarks/cosim_overhead.py: a tiny real run in SUMO with its timed sections, and bad arguments."""
from __future__ import annotations

import json

import pytest

from tests._benchmarks import load_benchmark

cosim_overhead = load_benchmark("cosim_overhead")


@pytest.mark.parametrize("argv, names", [
    (["--buses", "0"], "--buses"), (["--minutes", "0"], "--minutes"), (["--repeat", "0"], "--repeat"),
])
def test_a_bad_argument_is_one_line_naming_it_and_exit_2(argv, names, capsys):
    assert cosim_overhead.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("cosim_overhead: ") and names in err


@pytest.mark.sumo
def test_the_sections_split_a_real_step(capsys):
    assert cosim_overhead.main(["--buses", "3", "--minutes", "4", "--skip-untraced", "--sections",
                                "--per-bus-ecp", "--bare-subscribed", "--bare-read"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["warmup_simulated_s"] == cosim_overhead.WARMUP_S and out["buses_in_sumo_peak"] == 3
    # every part was timed in the run: SUMO, its reading, the plant, the ECP, the records; with
    # the fleet's one call and with each bus's own update
    for sec in (out["sections"], out["sections_per_bus_ecp"]):
        for part in ("sumo_step", "sumo_read", "plant", "ecp_updates", "trip_records", "trace"):
            assert sec[f"{part}_ms_per_step"] > 0.0, part
    assert out["ratio"] > 1.0 and out["bare_sumo_s"] > 0.0
    assert out["per_bus_ecp_ratio"] > 1.0 and out["per_bus_ecp_cosim_s"] > 0.0
    # the baseline drove the co-simulation's day: its passenger dwells replayed, step for step
    assert out["bare_dwells"] == "the co-simulation's, replayed"
    replay = out["bare_replay"]
    assert replay["dwells_replayed"] > 3 and replay["refused"] == 0
    assert replay["steps_with_other_vehicle_count"] == 0
    assert 0 < out["bare_sumo_own_step_s"] <= out["bare_sumo_s"]
    assert 0 < out["bare_subscribed_own_step_s"] <= out["bare_subscribed_sumo_s"]  # the ablations ran
    assert 0 < out["bare_read_own_step_s"] <= out["bare_read_sumo_s"]
