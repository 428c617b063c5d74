"""Battery: current root, coulomb counting, limits, charging taper, energy bookkeeping."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ecp.errors import InputError
from scenarios.plant.battery import BatteryParams, battery_step, charge_step, current_from_power

PACK = BatteryParams()


def test_pack_holds_288_kwh_between_600_and_750_volt():
    assert PACK.stored_energy_j(1.0) == pytest.approx(288e3 * 3600, rel=1e-12)
    assert PACK.stored_energy_j(0.0) == 0.0
    v = PACK.ocv_v(np.array([0.0, 0.5, 1.0]))
    assert v[0] == pytest.approx(180 * 3.30) and v[2] == pytest.approx(180 * 4.18)
    assert 590 < v[0] < v[1] < v[2] < 760
    # 288 kWh over a mean cell OCV of ~3.77 V x 180 cells is about 424 Ah.
    assert 400 * 3600 < PACK.capacity_as < 440 * 3600


def test_current_solves_power_equation_by_hand():
    # U = 700 V, R = 0.1 Ohm, P = 100 kW: 0.1 I^2 - 700 I + 1e5 = 0 -> I = (700 - sqrt(490000 - 40000)) / 0.2
    i = current_from_power(100e3, 700.0, 0.1)
    assert i == pytest.approx((700 - np.sqrt(450000.0)) / 0.2, rel=1e-12)
    assert (700 - 0.1 * i) * i == pytest.approx(100e3, rel=1e-12)
    assert current_from_power(100e3, 700.0, 0.0) == pytest.approx(100e3 / 700, rel=1e-12)


def test_soc_falls_by_the_coulomb_count():
    soc0 = np.array([0.6])
    step = battery_step(PACK, soc0, np.array([150e3]), 1.0)
    assert step.soc[0] == pytest.approx(0.6 - step.current_a[0] * 1.0 / PACK.capacity_as, rel=1e-12)
    # Terminal power is what was asked and U I = P.
    assert step.power_w[0] == pytest.approx(150e3, rel=1e-9)
    assert step.terminal_voltage_v[0] * step.current_a[0] == pytest.approx(150e3, rel=1e-9)
    assert not step.power_limited[0]


def test_power_beyond_maximum_is_clipped_and_flagged_not_nan():
    weak = BatteryParams(resistance_ohm=1.0, max_discharge_power_w=5e6)  # U^2/4R ~ 115 kW at 50 %
    step = battery_step(weak, np.array([0.5, 0.5]), np.array([1e6, 50e3]), 1.0)
    assert np.all(np.isfinite(step.current_a))
    assert step.power_limited.tolist() == [True, False]
    ocv = step.ocv_v[0]
    assert step.power_w[0] == pytest.approx(ocv**2 / 4.0, rel=1e-6)
    assert step.current_a[0] == pytest.approx(ocv / 2.0, rel=1e-5)


def test_charging_tapers_above_cv_threshold_and_stops_full():
    offered = np.full(4, 400e3)
    step = charge_step(PACK, np.array([0.5, 0.8, 0.9, 1.0]), offered, 1.0)
    accepted = -step.power_w
    assert accepted[0] == pytest.approx(288e3, rel=1e-6)  # CC phase: the BMS limit
    assert accepted[2] == pytest.approx(0.5 * 288e3, rel=1e-3)  # half way through the taper
    assert accepted[3] == 0.0 and step.soc[3] == 1.0
    assert np.all(step.power_limited)
    assert np.all(step.soc[:3] > [0.5, 0.8, 0.9])


def test_charging_for_hours_approaches_but_never_exceeds_full():
    soc = np.array([0.2])
    for _ in range(3 * 3600 // 10):
        soc = charge_step(PACK, soc, np.array([150e3]), 10.0).soc
        assert 0.0 <= soc[0] <= 1.0
    assert soc[0] > 0.99


def test_empty_pack_delivers_only_what_is_left():
    step = battery_step(PACK, np.array([1e-7]), np.array([200e3]), 10.0)
    assert step.soc[0] == 0.0 and step.power_limited[0]
    assert 0 < step.power_w[0] < 200e3


def test_chemical_energy_equals_terminal_energy_plus_losses_over_a_cycle():
    rng = np.random.default_rng(3)
    soc = np.full(8, 0.95)
    term = np.zeros(8)
    loss = np.zeros(8)
    for _ in range(3000):
        p = rng.uniform(-150e3, 250e3, size=8)
        s = battery_step(PACK, soc, p, 1.0)
        term += s.power_w * 1.0
        loss += s.internal_loss_w * 1.0
        soc = s.soc
    drawn = PACK.stored_energy_j(0.95) - PACK.stored_energy_j(soc)
    assert np.all(drawn > 0)
    np.testing.assert_allclose(term + loss, drawn, rtol=1e-6)


@settings(max_examples=200, deadline=None)
@given(soc=st.floats(0.0, 1.0), power=st.floats(-600e3, 600e3), dt=st.floats(0.1, 5.0),
       temp=st.floats(-20.0, 45.0))
def test_soc_bounded_current_sign_follows_power(soc, power, dt, temp):
    pack = BatteryParams(temperature_c=temp)
    s = battery_step(pack, np.array([soc]), np.array([power]), dt)
    assert 0.0 <= s.soc[0] <= 1.0
    assert np.isfinite(s.current_a[0]) and np.isfinite(s.terminal_voltage_v[0])
    if power > 1e-3 and soc > 0:
        assert s.current_a[0] > 0 and s.soc[0] <= soc
    if power < -1e-3 and soc < 1:
        assert s.current_a[0] < 0 and s.soc[0] >= soc
    # Whatever was exchanged satisfies P = U I.
    assert s.power_w[0] == pytest.approx(s.terminal_voltage_v[0] * s.current_a[0], rel=1e-12, abs=1e-9)
    assert abs(s.power_w[0]) <= abs(power) + 1e-6


def test_colder_pack_has_higher_resistance():
    assert BatteryParams(temperature_c=0.0).resistance(0.5) > PACK.resistance(0.5)
    assert PACK.resistance(0.0) == pytest.approx(1.5 * PACK.resistance(0.5))


@pytest.mark.parametrize("kwargs, field", [
    ({"resistance_ohm": -0.1}, "resistance_ohm"),
    ({"ocv_soc": (0.0, 0.5), "ocv_cell_v": (3.0, 3.5)}, "ocv_soc"),
    ({"ocv_cell_v": (4.0,) + (3.0,) * 11}, "ocv_cell_v"),
    ({"cv_start_soc": 1.0}, "cv_start_soc"),
    ({"temperature_c": float("nan")}, "temperature_c"),
])
def test_bad_battery_params_name_the_field(kwargs, field):
    with pytest.raises(InputError, match=field):
        BatteryParams(**kwargs)


def test_bad_step_inputs_raise():
    with pytest.raises(InputError, match="power_w"):
        battery_step(PACK, np.array([0.5]), np.array([np.nan]), 1.0)
    with pytest.raises(InputError, match="soc"):
        battery_step(PACK, np.array([1.2]), np.array([0.0]), 1.0)
    with pytest.raises(InputError, match="charger_power_w"):
        charge_step(PACK, np.array([0.5]), np.array([-1.0]), 1.0)
