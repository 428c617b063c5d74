"""Live probe speeds and the congestion delay (ecp.live): hand-computed values, invariants."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ecp.errors import InputError
from ecp.live import CongestionDelay, ProbeSpeeds, bus_time_per_edge_s, edge_spans_m


# ---------------------------------------------------------------- ProbeSpeeds
def test_probe_means_hand_computed():
    """Two polls 180 s apart, tau_now 180 s: a = e^-1 on the first poll's weight."""
    p = ProbeSpeeds(3, tau_now_s=180.0, tau_usual_s=1800.0)
    p.update(0.0, [10.0, 8.0, np.nan], [2, 1, 0])
    np.testing.assert_allclose(p.now_mps[:2], [10.0, 8.0], rtol=1e-12)
    assert math.isnan(p.now_mps[2])
    np.testing.assert_allclose(p.ratio(), [1.0, 1.0, 1.0], rtol=1e-12)  # both means equal so far
    p.update(180.0, [4.0, np.nan, np.nan], [3, 0, 0])
    a_now, a_us = math.exp(-1.0), math.exp(-0.1)
    now0 = (a_now * 2 * 10.0 + 3 * 4.0) / (a_now * 2 + 3)
    us0 = (a_us * 2 * 10.0 + 3 * 4.0) / (a_us * 2 + 3)
    assert p.now_mps[0] == pytest.approx(now0, rel=1e-12)
    assert p.usual_mps[0] == pytest.approx(us0, rel=1e-12)
    assert p.ratio()[0] == pytest.approx(us0 / now0, rel=1e-12)
    assert p.ratio()[0] > 1.0  # the speed dropped: slower than usual
    # no vehicle on edge 1: its means stay; edge 2 never had data: ratio 1
    assert p.now_mps[1] == 8.0 and p.usual_mps[1] == 8.0
    assert p.ratio()[1] == 1.0 and p.ratio()[2] == 1.0
    assert p.has_data.tolist() == [True, True, False]


def test_probe_empty_edge_keeps_value_even_after_a_long_gap():
    p = ProbeSpeeds(1)
    p.update(0.0, [7.0], [1])
    p.update(1e7, [np.nan], [0])  # weight decays to 0 (underflow): the mean must survive
    assert p.now_mps[0] == 7.0 and p.usual_mps[0] == 7.0
    p.update(1e7 + 30.0, [3.0], [1])  # and the next reading takes over entirely
    assert p.now_mps[0] == pytest.approx(3.0, abs=1e-9)


def test_probe_given_usual_and_floor():
    p = ProbeSpeeds(3, usual_mps=[12.0, np.nan, 10.0], min_speed_mps=1.0)
    p.update(0.0, [6.0, 5.0, 0.0], [1, 1, 4])
    r = p.ratio()
    assert r[0] == pytest.approx(2.0, rel=1e-12)
    assert r[1] == 1.0  # no usual speed known for that edge
    assert r[2] == pytest.approx(10.0, rel=1e-12)  # a standing queue: floored at 1 m/s


def test_probe_converges_to_a_constant_speed():
    p = ProbeSpeeds(2, tau_now_s=60.0, tau_usual_s=600.0)
    p.update(0.0, [14.0, 14.0], [1, 1])
    for k in range(1, 200):
        p.update(30.0 * k, [5.0, 14.0], [2, 2])
    # after 100 tau_now the first reading's weight is e^-100 of the rest: now = 5
    assert p.now_mps[0] == pytest.approx(5.0, rel=1e-9)
    assert p.usual_mps[0] == pytest.approx(5.0, rel=1e-3)  # 10 tau_usual: e^-10 left
    assert p.ratio()[1] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("kwargs, field", [
    (dict(n_edges=0), "n_edges"), (dict(n_edges=2.5), "n_edges"),
    (dict(n_edges=2, tau_now_s=0.0), "tau_now_s"), (dict(n_edges=2, tau_usual_s=float("nan")), "tau_usual_s"),
    (dict(n_edges=2, usual_mps=[1.0]), "usual_mps"), (dict(n_edges=2, usual_mps=[1.0, -2.0]), "usual_mps"), (dict(n_edges=2, usual_mps=[1.0, np.inf]), "usual_mps"),
    (dict(n_edges=2, min_speed_mps=-1), "min_speed_mps"),
])
def test_probe_bad_construction(kwargs, field):
    n = kwargs.pop("n_edges")
    with pytest.raises(InputError, match=field):
        ProbeSpeeds(n, **kwargs)


def test_probe_bad_update():
    p = ProbeSpeeds(2)
    with pytest.raises(InputError, match="speed_mps"):
        p.update(0.0, [1.0], [1, 1])
    with pytest.raises(InputError, match="vehicles"):
        p.update(0.0, [1.0, 1.0], [1, -1])
    with pytest.raises(InputError, match="speed_mps"):
        p.update(0.0, [np.nan, 1.0], [1, 1])  # NaN only allowed where there is no vehicle
    with pytest.raises(InputError, match="time_s"):
        p.update(float("nan"), [1.0, 1.0], [1, 1])
    p.update(10.0, [1.0, 1.0], [1, 1])
    with pytest.raises(InputError, match="before the last update"):
        p.update(5.0, [1.0, 1.0], [1, 1])


# ---------------------------------------------------------------- bus times
STARTS = np.array([-20.0, 100.0, 250.0, 600.0])
LENGTH = 1000.0


def test_edge_spans_clip_to_the_route():
    lo, hi = edge_spans_m(STARTS, LENGTH)
    np.testing.assert_array_equal(lo, [0.0, 100.0, 250.0, 600.0])
    np.testing.assert_array_equal(hi, [100.0, 250.0, 600.0, 1000.0])


def test_bus_time_constant_speed_and_dwell():
    """10 m/s, a 30 s dwell at 400 m (edge 2): times 10, 15, 35+30, 40 s."""
    d = np.concatenate([np.arange(0.0, 401.0, 10.0), np.full(30, 400.0), np.arange(410.0, 1001.0, 10.0)])
    t = np.arange(d.size, dtype=float)
    got = bus_time_per_edge_s(d, t, STARTS, LENGTH)
    np.testing.assert_allclose(got, [10.0, 15.0, 65.0, 40.0], atol=1e-9)
    assert got.sum() == pytest.approx(t[-1] - t[0], abs=1e-9)


def test_bus_time_standstill_on_a_boundary_goes_to_the_next_edge():
    d = np.array([0.0, 100.0, 100.0, 100.0, 250.0, 600.0, 1000.0])
    t = np.array([0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
    np.testing.assert_allclose(bus_time_per_edge_s(d, t, STARTS, LENGTH), [10.0, 30.0, 10.0, 10.0], atol=1e-12)


def test_bus_time_ignores_matched_jitter_backwards():
    d = np.array([0.0, 120.0, 110.0, 300.0, 1000.0])  # 110 < 120: the matcher jittered back
    t = np.array([0.0, 12.0, 13.0, 30.0, 100.0])
    got = bus_time_per_edge_s(d, t, STARTS, LENGTH)
    # boundary 100 m: between (0 m, 0 s) and (120 m, 12 s): 10 s; 250 m: on (120, 13)->(300, 30)
    t250 = 13.0 + 17.0 * (130.0 / 180.0)
    t600 = 30.0 + 70.0 * (300.0 / 700.0)
    np.testing.assert_allclose(got, [10.0, t250 - 10.0, t600 - t250, 100.0 - t600], rtol=1e-12)


def test_bus_time_bad_input():
    d = np.linspace(0, 1000, 11)
    t = np.arange(11.0)
    with pytest.raises(InputError, match="cover"):
        bus_time_per_edge_s(d * 0.5, t, STARTS, LENGTH)
    with pytest.raises(InputError, match="time_s"):
        bus_time_per_edge_s(d, t[::-1], STARTS, LENGTH)
    with pytest.raises(InputError, match="time_s"):
        bus_time_per_edge_s(d, t[:5], STARTS, LENGTH)
    with pytest.raises(InputError, match="edge_start_m"):
        bus_time_per_edge_s(d, t, [0.0, 300.0, 200.0], LENGTH)
    with pytest.raises(InputError, match="edge_start_m"):
        bus_time_per_edge_s(d, t, [0.0, 1200.0], LENGTH)
    with pytest.raises(InputError, match="route_length_m"):
        bus_time_per_edge_s(d, t, STARTS, float("nan"))


# ---------------------------------------------------------------- CongestionDelay
def test_delay_hand_computed():
    usual = np.array([10.0, 15.0, 65.0, 40.0])
    cd = CongestionDelay(STARTS, LENGTH, usual)
    assert cd.delay_s(0.0) == 0.0  # ratio 1 until told otherwise
    cd.set_ratio([2.0, 0.5, 1.2, 1.5])  # extra: 10, 0, 13, 20
    np.testing.assert_allclose(cd.extra_s, [10.0, 0.0, 13.0, 20.0], rtol=1e-12)
    assert cd.delay_s(-5.0) == pytest.approx(43.0, rel=1e-12)
    assert cd.delay_s(0.0) == pytest.approx(43.0, rel=1e-12)
    assert cd.delay_s(50.0) == pytest.approx(5.0 + 33.0, rel=1e-12)  # half of edge 0 ahead
    assert cd.delay_s(425.0) == pytest.approx(13.0 * 0.5 + 20.0, rel=1e-12)
    assert cd.delay_s(900.0) == pytest.approx(20.0 * 0.25, rel=1e-12)
    assert cd.delay_s(1000.0) == 0.0 and cd.delay_s(1500.0) == 0.0
    d = np.array([-5.0, 0.0, 50.0, 425.0, 900.0, 1000.0, 1500.0])
    np.testing.assert_allclose(cd.delay_series(d), [cd.delay_s(x) for x in d], rtol=1e-12, atol=1e-12)


def test_delay_bad_input():
    with pytest.raises(InputError, match="usual_bus_time_s"):
        CongestionDelay(STARTS, LENGTH, [1.0, 2.0])
    with pytest.raises(InputError, match="usual_bus_time_s"):
        CongestionDelay(STARTS, LENGTH, [1.0, 2.0, -1.0, 1.0])
    cd = CongestionDelay(STARTS, LENGTH, np.ones(4))
    with pytest.raises(InputError, match="ratio"):
        cd.set_ratio([1.0, np.nan, 1.0, 1.0])
    with pytest.raises(InputError, match="ratio"):
        cd.set_ratio([1.0, 0.0, 1.0, 1.0])
    with pytest.raises(InputError, match="distance_m"):
        cd.delay_s(float("nan"))
    with pytest.raises(InputError, match="distance_m"):
        cd.delay_series([0.0, float("inf")])


@st.composite
def delays(draw):
    n = draw(st.integers(1, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    starts = np.concatenate([[-rng.uniform(0, 30)], np.cumsum(rng.uniform(1, 300, n - 1))])
    length = max(starts[-1], 0.0) + rng.uniform(1, 300)
    usual = rng.uniform(0, 120, n)
    ratio = rng.uniform(0.3, 4.0, n)
    return starts, length, usual, ratio, rng


@settings(max_examples=60, deadline=None)
@given(delays())
def test_delay_properties(case):
    starts, length, usual, ratio, rng = case
    cd = CongestionDelay(starts, length, usual)
    cd.set_ratio(ratio)
    d = np.sort(rng.uniform(-50, length + 50, 200))
    d = np.concatenate([[-1.0], d, starts[starts > 0]])  # before the start, the boundaries
    d.sort()
    series = cd.delay_series(d)
    assert np.all(series >= 0)
    assert np.all(np.diff(series) <= 1e-9 * max(1.0, series.max()))
    assert series[0] == pytest.approx(np.sum(usual * np.maximum(0, ratio - 1)), rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(series, [cd.delay_s(x) for x in d], rtol=1e-9, atol=1e-9)
    cd.set_ratio(np.minimum(ratio, 1.0))
    assert np.all(cd.delay_series(d) == 0.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_bus_times_add_up_to_the_trip(seed):
    rng = np.random.default_rng(seed)
    n_e = rng.integers(1, 20)
    starts = np.concatenate([[-5.0], np.cumsum(rng.uniform(5, 200, n_e - 1))])
    length = starts[-1] + rng.uniform(5, 200)
    step = np.where(rng.random(300) < 0.2, 0.0, rng.uniform(0, 10, 300))
    d = np.concatenate([[0.0], np.cumsum(step)])
    d = np.minimum(d * (length / d[-1]), length) if d[-1] > 0 else np.linspace(0, length, d.size)
    d[-1] = length
    t = np.cumsum(rng.uniform(0.5, 2.0, d.size))
    got = bus_time_per_edge_s(d, t, starts, length)
    assert np.all(got >= -1e-9)
    first_end = t[np.searchsorted(d, length, side="left")]
    assert got.sum() == pytest.approx(first_end - t[0], rel=1e-9)


def test_probe_ratio_min_weight():
    """An edge whose "now" mean rests on fewer vehicles than min_weight reads ratio 1."""
    p = ProbeSpeeds(2, usual_mps=[10.0, 10.0])
    p.update(0.0, [5.0, 5.0], [1, 3])
    np.testing.assert_allclose(p.ratio(), [2.0, 2.0], rtol=1e-12)
    np.testing.assert_allclose(p.ratio(min_weight=2.0), [1.0, 2.0], rtol=1e-12)
    np.testing.assert_allclose(p.weight_now, [1.0, 3.0], rtol=1e-12)
    with pytest.raises(InputError, match="min_weight"):
        p.ratio(min_weight=-1.0)
