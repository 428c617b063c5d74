"""Modes beyond the paper: learned stops, remaining-energy scale, prediction intervals."""
import numpy as np
import pytest

from hypothesis import given, settings, strategies as st

import ecp
from ecp.dwell import StopHistory
from ecp.history import LineHistory, stop_cost, unexpected_stops
from ecp.intervals import ErrorQuantiles, RemainingScale, RunningErrorQuantiles, cross_fitted
from ecp.prediction import TRAFFIC_AWARE, LineModel, Samples

P = ecp.BusParams()


def straight(n=201, step=10.0):
    d = np.arange(n) * step
    stop = np.zeros(n, bool)
    stop[[0, 100, n - 1]] = True  # bus stops at 0, 1000 m and the end (2000 m)
    return ecp.Route(d, np.full(n, 50 / 3.6), np.zeros(n), stop)


def trace_with_standstill(at_m, seconds=20, length_m=2000.0):
    """A trip at 10 m/s that stands still at the bus stops and at ``at_m``."""
    d, v = [], []
    x = 0.0
    for stop in sorted([1000.0, *at_m]) + [length_m]:
        while x < stop:
            d.append(x)
            v.append(10.0)
            x = min(x + 10.0, stop)
        d += [stop] * seconds
        v += [0.0] * seconds
    return np.array(d), np.array(v), np.arange(len(d), dtype=float)


def test_unexpected_stops_leave_out_the_bus_stops():
    route = straight()
    ev = unexpected_stops(route, *trace_with_standstill([500.0, 1500.0]))
    np.testing.assert_allclose(ev.distance_m, [500.0, 1500.0])
    np.testing.assert_allclose(ev.duration_s, [20.0, 20.0])


def test_stop_cost_equals_the_profile_with_that_stop_added():
    route = straight()
    de, dt = stop_cost(route, P, np.array([50]), 15000.0)
    with_stop = ecp.Route(route.distance_m, route.speed_limit_mps, route.curvature_per_m,
                          route.is_stop | (np.arange(route.n_points) == 50))
    e0 = ecp.remaining_energy_j(ecp.predict_velocity(route, 0, 0.0, P), 15000.0, P)
    e1 = ecp.remaining_energy_j(ecp.predict_velocity(with_stop, 0, 0.0, P), 15000.0, P)
    assert de[0] == pytest.approx(e1 - e0, rel=1e-9) and de[0] > 0  # re-acceleration costs
    t0 = ecp.predict_velocity(route, 0, 0.0, P).time_s[-1]
    t1 = ecp.predict_velocity(with_stop, 0, 0.0, P).time_s[-1]
    assert dt[0] == pytest.approx(t1 - t0, rel=1e-9) and dt[0] > 0


def test_history_learns_stop_probabilities_and_expected_energy():
    route = straight()
    hist = LineHistory(route, P)
    for stops in ([500.0], [500.0], [500.0], []):
        hist.add_trip(*trace_with_standstill(stops))
    point, prob, wait = hist.places()
    assert len(point) == 1 and prob[0] == pytest.approx(0.75) and wait[0] == pytest.approx(20.0)
    de, dt = stop_cost(route, P, point, 15000.0)
    extra_e, extra_t = hist.expected_extra(0.0, 15010.0)  # taken to the nearest 50 kg
    assert extra_e == pytest.approx(0.75 * de[0]) and extra_t == pytest.approx(0.75 * (dt[0] + 20.0))
    assert hist.expected_extra(600.0, 15000.0) == (0.0, 0.0)  # the place is behind the bus
    model = LineModel(route, hist, StopHistory(route), None, ecp.OnlineECP(route, P))
    x = Samples("L", np.array([0.0, 600.0]), np.zeros(2), np.full(2, 15000.0), np.zeros(2),
                np.full(2, 1e7), np.full(2, 100.0))
    series, t = TRAFFIC_AWARE.predict(model, x)
    np.testing.assert_allclose(series, [1e7 + extra_e, 1e7])
    np.testing.assert_allclose(t, [100.0 + extra_t, 100.0])


def test_remaining_scale_recovers_a_systematic_underestimate():
    trips = []
    for final in (10e6, 12e6, 11e6):
        consumed = np.linspace(0.0, final, 50)
        remaining = (final - consumed) / 1.2  # the model predicts 20 % too little ahead
        trips.append((consumed, consumed + remaining, final))
    k = RemainingScale.calibrate(trips)
    assert k.value == pytest.approx(1.2) and k.n_trips == 3
    c, t, f = trips[0]
    np.testing.assert_allclose(k.apply(c, t), f)


def test_conformal_p90_covers_new_trips():
    rng = np.random.default_rng(5)
    prog = np.linspace(0, 1, 20)

    def trip():
        final = 10e6
        err = rng.normal(0.0, 0.05)  # exchangeable relative errors
        return prog, np.full(prog.size, final / (1 + err)), final

    covered = []
    for _ in range(300):  # the guarantee is over calibration sets: average over many
        q = ErrorQuantiles.calibrate([trip() for _ in range(30)])
        for _ in range(20):
            _, pred, final = trip()
            covered.append(final <= q.interval(pred[0], 0.0)[1])
    # split conformal, n = 30: coverage 28/31 = 0.903 in expectation; 6000 draws: +-0.004
    assert np.mean(covered) >= 0.89
    with pytest.raises(ecp.InputError, match="at least 3 trips"):
        ErrorQuantiles.calibrate([trip()])


def _calibrate_from_scratch(trips, bins=10, q_low=0.10, q_high=0.90):
    """The calibration as written before the running accumulator: every trip's errors again."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    per_bin = [[] for _ in range(bins)]
    for progress, pred, final in trips:
        prog = np.maximum.accumulate(np.asarray(progress, float))
        pred = np.asarray(pred, float)
        first = np.searchsorted(prog, edges[:-1], side="left")
        for b, i in enumerate(first):
            if i < prog.size and prog[i] < edges[b + 1] and pred[i] > 0:
                per_bin[b].append((final - pred[i]) / pred[i])
    n = len(trips)
    lo = [np.quantile(x, max(0.0, np.floor((len(x) + 1) * q_low - 1) / len(x)), method="lower")
          if x else 0.0 for x in per_bin]
    hi = [np.quantile(x, min(1.0, np.ceil((len(x) + 1) * q_high) / len(x)), method="higher")
          if x else 0.0 for x in per_bin]
    return np.array(lo), np.array(hi), n


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(3, 40))
def test_the_running_calibration_equals_calibrating_every_trip_again(seed, n):
    """A service day recalibrates after every trip from the accumulated per-trip errors; at
    every count the interval is the from-scratch one to the bit (trips of uneven length, some
    with a progress that goes back or skips bins, some predictions zero)."""
    rng = np.random.default_rng(seed)
    trips = []
    for _ in range(n):
        m = int(rng.integers(1, 30))
        prog = np.sort(rng.uniform(0.0, 1.0, m)) if rng.random() < 0.8 else rng.uniform(0.0, 1.2, m)
        pred = rng.uniform(5e6, 15e6, m) * (rng.random(m) > 0.1)
        trips.append((prog, pred, float(rng.uniform(5e6, 15e6))))
    running = RunningErrorQuantiles()
    for k, trip in enumerate(trips, start=1):
        running.add(*trip)
        if k < 3:
            with pytest.raises(ecp.InputError, match="at least 3 trips"):
                running.quantiles()
            continue
        q = running.quantiles()
        lo, hi, count = _calibrate_from_scratch(trips[:k])
        assert q.n_trips == count
        np.testing.assert_array_equal(q.low, lo)
        np.testing.assert_array_equal(q.high, hi)
        whole = ErrorQuantiles.calibrate(trips[:k])
        np.testing.assert_array_equal(whole.low, lo)
        np.testing.assert_array_equal(whole.high, hi)


def test_a_prior_predicts_before_the_first_trip_and_the_trips_take_over():
    route = straight()
    prior = (np.array([50]), np.array([0.5]), np.array([10.0]))  # a signal at 500 m
    hist = LineHistory(route, P, prior=prior, prior_trips=3.0)
    point, prob, wait = hist.places()
    assert list(point) == [50] and prob[0] == pytest.approx(0.5) and wait[0] == pytest.approx(10.0)
    assert hist.expected_extra(0.0, 15000.0)[0] > 0  # the cold start already expects a stop
    for _ in range(3):
        hist.add_trip(*trace_with_standstill([500.0]))  # every trip stands there 20 s
    point, prob, wait = hist.places()
    assert list(point) == [50]
    assert prob[0] == pytest.approx((3 + 3 * 0.5) / (3 + 3))
    assert wait[0] == pytest.approx((3 * 20.0 + 1.5 * 10.0) / 4.5)
    # two stop lines in one place count as one stop at most
    twin = (np.array([48, 49]), np.array([0.8, 0.8]), np.array([10.0, 10.0]))  # 480, 490 m
    point, prob, _ = LineHistory(route, P, prior=twin).places()
    assert len(point) == 1 and prob[0] == pytest.approx(1.0)


def test_cross_fitting_scores_each_group_with_the_others_only():
    items = [("a", 1.0), ("a", 2.0), ("b", 10.0), ("c", 100.0)]
    rows = cross_fitted(items, lambda x: x[0], lambda rest: sum(v for _, v in rest),
                        lambda x, fitted: [(x[1], fitted)])
    # each item's model is the sum over the other groups' items
    assert rows == [(1.0, 110.0), (2.0, 110.0), (10.0, 103.0), (100.0, 13.0)]
    assert cross_fitted(items[:2], lambda x: x[0], sum, lambda x, m: [m]) == []  # one group
