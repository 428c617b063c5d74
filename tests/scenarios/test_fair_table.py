"""The fair-comparison table: policies from the sweeps' modes, pairs by seed, layover check."""
import numpy as np
import pandas as pd
import pytest

from scenarios.fair_table import METRICS, min_layover_s, paired, table


def _rows():
    rows = []
    for seed, (st, dy, nop) in {1: (3, 1, 2), 2: (5, 2, 2), 3: (4, 4, 4)}.items():
        for policy, late in (("static", st), ("dynamic", dy), ("dynamic_no_predictions", nop)):
            rows.append({"traffic": "heavy", "seed": seed, "policy": policy,
                         **{m: 0.0 for m in METRICS}, "late_departures_3min": float(late)})
    return pd.DataFrame(rows)


def test_paired_differences_by_seed_with_a_t_interval():
    s = _rows()
    mean, half, n = paired(s[s.policy == "dynamic"], s[s.policy == "static"], "late_departures_3min")
    d = np.array([1 - 3, 2 - 5, 4 - 4], float)
    assert n == 3 and mean == pytest.approx(d.mean())
    assert half == pytest.approx(4.302653 * d.std(ddof=1) / np.sqrt(3), rel=1e-5)  # t(0.975, 2)
    text = table(s)
    assert "traffic heavy (seeds 1, 2, 3)" in text and "(n=3)" in text


def test_smallest_layover_over_runs_modes_and_buses():
    trips = pd.DataFrame({"run_id": ["r"] * 4, "mode": ["static"] * 3 + ["dynamic"],
                          "bus_id": ["a", "a", "b", "a"], "status": ["served"] * 4,
                          "actual_departure_s": [0.0, 1500.0, 100.0, 1000.0],
                          "actual_arrival_s": [1200.0, 2500.0, 900.0, 2000.0]})
    assert min_layover_s(trips) == 300.0  # a: 1200 -> 1500; b and dynamic's a have one trip
