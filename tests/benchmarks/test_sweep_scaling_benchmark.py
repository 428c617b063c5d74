"""benchmarks/sweep_scaling.py: a tiny real sweep on a local dask cluster, warm-up first."""
from __future__ import annotations

import json

import pytest

from tests._benchmarks import load_benchmark

sweep_scaling = load_benchmark("sweep_scaling")


@pytest.mark.sumo
def test_a_tiny_sweep_is_timed_after_an_untimed_warm_up(capsys):
    assert sweep_scaling.main(["--runs", "2", "--workers", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["runs"] == 2 and out["warmup_runs"] == 2
    (row,) = out["by_workers"]
    assert row["workers"] == 1 and row["wall_s"] > 0 and row["efficiency"] is None


def test_a_bad_worker_count_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        sweep_scaling.main(["--workers", "0"])
    assert exc.value.code == 2 and "worker counts >= 1" in capsys.readouterr().err
