"""Per-bus draws: reproducible, independent per bus, inside the documented ranges."""
import dataclasses

import numpy as np
import pytest

from ecp.errors import InputError
from ecp.loss import DriveLine
from scenarios.plant.fleet import (PERTURBED_LOSS_FIELDS, FleetDistributions, draw_fleet,
                                   hvac_aux_power_w)


def test_draws_reproducible_from_seed_and_differ_between_seeds():
    assert draw_fleet(6, 42) == draw_fleet(6, 42)
    assert draw_fleet(6, 42) != draw_fleet(6, 43)


def test_adding_a_bus_does_not_change_the_others():
    small, big = draw_fleet(3, 7), draw_fleet(10, 7)
    assert big[:3] == small
    assert len({b.empty_mass_kg for b in big}) == 10  # and buses are not copies of each other


def test_draws_stay_in_documented_ranges():
    dist = FleetDistributions()
    fleet = draw_fleet(300, 1, dist)
    nominal = DriveLine()
    for b in fleet:
        assert 12_500 <= b.empty_mass_kg <= 13_500
        assert 70 <= b.capacity_passengers <= 90
        assert 0.0063 <= b.rolling_coef <= 0.0077
        assert 3.192 <= b.aero_coef_kg_per_m <= 3.528
        assert 100e3 <= b.regen_limit_w <= 150e3
        for name in PERTURBED_LOSS_FIELDS:
            assert 0.85 <= getattr(b.drive_line, name) / getattr(nominal, name) <= 1.15
        assert b.drive_line.gear_ratio == nominal.gear_ratio
    bias = np.array([b.ecas_bias_fraction for b in fleet])
    assert bias.mean() == pytest.approx(0.019, abs=0.001)
    c_r = np.array([b.rolling_coef for b in fleet])
    assert c_r.mean() == pytest.approx(0.007, rel=0.02)
    assert c_r.std() > 0.0003  # really spread, not the nominal value


def test_aux_power_depends_on_ambient_temperature():
    assert hvac_aux_power_w(18.0) == pytest.approx(2000.0)
    assert hvac_aux_power_w(-10.0) == pytest.approx(2000 + 400 * 25)
    assert hvac_aux_power_w(35.0) == pytest.approx(2000 + 500 * 13)
    cold = draw_fleet(50, 5, FleetDistributions(ambient_temperature_c=-10.0))
    mild = draw_fleet(50, 5)
    aux_cold = np.array([b.aux_power_w for b in cold])
    assert np.all((aux_cold >= 0.9 * 12e3) & (aux_cold <= 1.1 * 12e3))
    assert np.all(aux_cold > np.array([b.aux_power_w for b in mild]))


def test_from_mapping_reads_toml_tables_and_rejects_unknown_keys():
    import tomllib
    table = tomllib.loads("rolling_coef = [0.006, 0.008]\nambient_temperature_c = 0.0\n")
    dist = FleetDistributions.from_mapping(table)
    assert dist.rolling_coef == (0.006, 0.008) and dist.ambient_temperature_c == 0.0
    with pytest.raises(InputError, match="rolling_coeff"):
        FleetDistributions.from_mapping({"rolling_coeff": [0.006, 0.008]})


@pytest.mark.parametrize("kwargs, field", [
    ({"empty_mass_kg": (13_500.0, 12_500.0)}, "empty_mass_kg"),
    ({"rolling_coef": (0.007,)}, "rolling_coef"),
    ({"kneel_probability": 1.5}, "kneel_probability"),
    ({"capacity_passengers": (70.5, 90)}, "capacity_passengers"),
    ({"ambient_temperature_c": float("inf")}, "ambient_temperature_c"),
])
def test_bad_distributions_name_the_field(kwargs, field):
    with pytest.raises(InputError, match=field):
        FleetDistributions(**kwargs)


def test_bad_fleet_arguments():
    with pytest.raises(InputError, match="n_buses"):
        draw_fleet(0, 1)
    with pytest.raises(InputError, match="seed"):
        draw_fleet(2, -1)
    with pytest.raises(InputError, match="empty_mass_kg"):
        dataclasses.replace(draw_fleet(1, 1)[0], empty_mass_kg=float("nan"))
