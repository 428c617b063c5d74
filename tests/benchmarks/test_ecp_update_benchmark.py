"""benchmarks/ecp_update.py: a tiny run, the fleet call included, on the same states."""
from __future__ import annotations

import json

from tests._benchmarks import load_benchmark

ecp_update = load_benchmark("ecp_update")


def test_a_tiny_run_times_every_path_and_they_agree(capsys):
    assert ecp_update.main(["--buses", "4", "--steps", "30", "--loop-samples", "4"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["updates_timed"] == out["fleet_updates_timed"] == 4 * 30
    assert out["fleet_equals_update_bit_for_bit"] and out["meets_equality_target"]
    for key in ("update_median_us", "fleet_update_per_bus_us", "loop_median_us"):
        assert out[key] > 0.0, key
