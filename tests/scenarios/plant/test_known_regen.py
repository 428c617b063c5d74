"""The regeneration limit the operator knows, as the ``paper_fitted`` mode gets it (one
function, called by the evaluation and by the main job's ``scenarios.app.modes_of``)."""
from __future__ import annotations

import pytest

from scenarios.plant.external import BusPowertrain, known_regen_limit_w


def test_each_truth_has_its_operator_value():
    rng = (100e3, 150e3)
    assert known_regen_limit_w("testbed", rng) == pytest.approx(125e3)
    assert known_regen_limit_w("testbed", rng, regen_limit_ablated=True) is None
    assert known_regen_limit_w("mmpevem", rng) == BusPowertrain().max_regen_power_w
    assert known_regen_limit_w("sumo_energy", rng) is None

