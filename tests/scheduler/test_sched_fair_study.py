from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from scheduler.fair_study import fleet_search_start, one_day, paired, study_instance
from scheduler.plan import FleetLowerBound, StaticPlanConfig
from scheduler.static_plan import plan_static


def test_paired_differences_and_interval():
    f = pd.DataFrame({"traffic": ["heavy"] * 6, "policy": ["static"] * 3 + ["dynamic"] * 3,
                      "seed": [1, 2, 3] * 2, "smallest_fleet": [12, 13, 12, 11, 12, 10]})
    t = paired(f, "smallest_fleet").set_index("policy")
    d = np.array([-1.0, -1.0, -2.0])
    assert t.loc["dynamic", "diff_vs_static"] == pytest.approx(d.mean())
    assert t.loc["dynamic", "ci95_half"] == pytest.approx(4.302653 * d.std(ddof=1) / np.sqrt(3), rel=1e-5)
    assert t.loc["static", "diff_vs_static"] == 0.0 and t.loc["dynamic", "n"] == 3


def test_one_study_day_under_the_shared_rules():
    plan = plan_static(study_instance(40), StaticPlanConfig(), "auto")
    row = one_day("dynamic_no_predictions", plan.fleet_size, plan, "normal", 1, 30.0)
    assert row["trips_planned"] == 72 and row["layover_violations"] == 0
    assert row["trips_served"] + row["trips_cancelled"] <= row["trips_planned"]


def test_the_fleet_search_starts_below_the_chain_bound():
    # the chain bound holds for the planning model only: a replayed day may need fewer buses
    plan = SimpleNamespace(lower_bound=FleetLowerBound(overlap=10, energy=9, chain=12))
    assert fleet_search_start(plan) == 10
