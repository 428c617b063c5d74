"""The regeneration limit the operator knows, as the ``paper_fitted`` mode gets it: one
function for the evaluation and the main job."""
from __future__ import annotations

import pytest

from scenarios.config import default_scenario
from scenarios.plant import FleetDistributions
from scenarios.plant.external import BusPowertrain, known_regen_limit_w
from scenarios.wiring import wire


def test_each_truth_has_its_operator_value():
    rng = (100e3, 150e3)
    assert known_regen_limit_w("testbed", rng) == pytest.approx(125e3)
    assert known_regen_limit_w("testbed", rng, regen_limit_ablated=True) is None
    assert known_regen_limit_w("mmpevem", rng) == BusPowertrain().max_regen_power_w
    assert known_regen_limit_w("sumo_energy", rng) is None


def test_main_job_and_evaluation_agree_on_the_default_fleet():
    w = wire(default_scenario())
    assert w.plant.fleet.regen_limit_w == FleetDistributions().regen_limit_w
    lo, hi = w.plant.fleet.regen_limit_w
    assert known_regen_limit_w(w.plant.model, w.plant.fleet.regen_limit_w) == pytest.approx(0.5 * (lo + hi))
