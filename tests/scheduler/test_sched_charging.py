import numpy as np
from hypothesis import given, settings, strategies as st

from scheduler.charging import soc_after, time_to_soc
from scheduler.model import Charger

C = 288 * 3.6e6
CH = Charger("c", "A", 300e3, cv_threshold_soc=0.8, efficiency=1.0)


def test_cc_region_is_linear_by_hand():
    # 300 kW for 1728 s = 144 kWh = 0.5 of a 288 kWh pack
    assert np.isclose(soc_after(0.2, 1728.0, CH, C), 0.7)


def test_cv_region_exponential_by_hand():
    k = 300e3 / C
    t = 1000.0
    expected = 1.0 - 0.2 * np.exp(-k * t / 0.2)
    assert np.isclose(soc_after(0.8, t, CH, C), expected)


def test_target_caps_the_soc():
    assert soc_after(0.3, 1e5, CH, C, target_soc=0.9) == 0.9


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 0.94), st.floats(0.01, 0.05))
def test_time_to_soc_inverts_soc_after(s0, ds):
    target = s0 + ds
    t = float(time_to_soc(s0, target, CH, C))
    assert np.isclose(soc_after(s0, t, CH, C), target, atol=1e-9)
    assert soc_after(s0, 0.999 * t, CH, C) < target


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.0, 1e5))
def test_soc_stays_in_unit_interval_and_never_drops(s0, t):
    s = float(soc_after(s0, t, CH, C))
    assert s0 - 1e-12 <= s <= 1.0
