import numpy as np
import pytest

from ecp.errors import InputError
from scheduler.model import BatterySpec, Charger, DeadheadLeg, DeadheadMatrix, Fleet, TouTariff, Trip
from tests.scheduler.sched_helpers import two_terminal_instance


def test_trip_rejects_arrival_before_departure_naming_the_field():
    with pytest.raises(InputError, match="arrival_s"):
        Trip("t1", "L", 0, 100.0, 50.0, "A", "B", 1000.0, 1e6)


def test_trip_rejects_nan_energy():
    with pytest.raises(InputError, match="planned_energy_j"):
        Trip("t1", "L", 0, 0.0, 50.0, "A", "B", 1000.0, float("nan"))


def test_battery_reserve_must_lie_inside_window():
    with pytest.raises(InputError, match="reserve_soc"):
        BatterySpec(soc_min=0.2, reserve_soc=0.1)


def test_fleet_and_charger_validation():
    with pytest.raises(InputError, match="n_buses"):
        Fleet(0)
    with pytest.raises(InputError, match="points"):
        Charger("c", "A", 1e5, points=0)


def test_deadhead_matrix_names_missing_leg():
    with pytest.raises(InputError, match="missing leg"):
        DeadheadMatrix.from_legs({("A", "B"): DeadheadLeg(1, 1, 1), ("B", "C"): DeadheadLeg(1, 1, 1)})


def test_instance_rejects_location_outside_deadheads():
    with pytest.raises(InputError, match="'X'"):
        two_terminal_instance([("t1", 0, 100, "A", "X", 10)])


def test_tariff_bands_and_wraparound():
    tar = TouTariff(((0.0, 0.1), (3600.0, 0.3)))
    np.testing.assert_allclose(tar.price_eur_per_kwh([0, 3599, 3600, 86400 + 10]), [0.1, 0.1, 0.3, 0.1])
    with pytest.raises(InputError, match="tariff"):
        TouTariff(((10.0, 0.1),))
