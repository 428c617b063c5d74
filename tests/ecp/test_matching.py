"""Map matching: eq. (1) and the on-line tracker."""
import math

import numpy as np
import pytest

import ecp
from ecp.matching import RouteTracker, match_nearest


def out_and_back(lane_offset_m=3.0):
    """500 m east, a U-turn, 500 m back on the other side of the same street."""
    x = np.concatenate([np.linspace(0, 500, 51), np.linspace(500, 0, 51)[1:]])
    y = np.concatenate([np.zeros(51), np.full(50, lane_offset_m)])
    d = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    stop = np.zeros(x.size, bool)
    stop[[0, -1]] = True
    return ecp.Route(d, np.full(x.size, 13.9), np.zeros(x.size), stop, x_m=x, y_m=y)


def test_eq1_nearest_segment_by_hand():
    r = out_and_back()
    m = match_nearest(r, 123.0, -1.0)
    assert m.index == 12 and m.distance_m == pytest.approx(123.0) and m.offset_m == pytest.approx(1.0)


def test_eq1_alone_confuses_the_two_passes_but_the_tracker_does_not():
    r = out_and_back()
    tr = RouteTracker(r)
    rng = np.random.default_rng(0)
    # drive out and back at 10 m/s with 2 m GPS noise: the foot point must follow the pass
    s_true = np.arange(0.0, r.length_m, 10.0)
    x = np.interp(s_true, r.distance_m, r.x_m) + rng.normal(0, 2.0, s_true.size)
    y = np.interp(s_true, r.distance_m, r.y_m) + rng.normal(0, 2.0, s_true.size)
    got = np.array([tr.match(a, b, 10.0, 1.0).distance_m for a, b in zip(x, y)])
    assert np.max(np.abs(got - s_true)) < 12.0  # GPS noise, never the other pass (>= 500 m off)
    wrong = sum(abs(match_nearest(r, a, b).distance_m - s) > 100 for a, b, s in zip(x, y, s_true))
    assert wrong > 0  # eq. (1) alone does jump to the opposite pass here


def test_loop_route_start_and_end_are_told_apart():
    ang = np.linspace(0, 2 * math.pi, 200)
    x, y = 300 * np.cos(ang), 300 * np.sin(ang)
    d = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    stop = np.zeros(x.size, bool)
    stop[[0, -1]] = True
    r = ecp.Route(d, np.full(x.size, 10.0), np.full(x.size, 1 / 300), stop, x_m=x, y_m=y)
    tr = RouteTracker(r)
    assert tr.match(300.0, 0.5, 0.0, 1.0).distance_m < 5.0  # the start, not the end
    for s in np.arange(10.0, r.length_m, 10.0):
        m = tr.match(float(np.interp(s, d, x)), float(np.interp(s, d, y)), 10.0, 1.0)
    assert m.distance_m > r.length_m - 15.0


def test_no_jump_backwards_beyond_gps_noise():
    r = out_and_back()
    tr = RouteTracker(r, gps_noise_m=10.0)
    for s in range(0, 201, 10):
        tr.match(float(s), 0.0, 10.0, 1.0)
    m = tr.match(150.0, 0.0, 0.0, 1.0)  # a fix 50 m behind
    assert m.distance_m >= 190.0


def test_off_route_is_reported_and_held():
    r = out_and_back()
    tr = RouteTracker(r, off_route_m=40.0)
    for s in range(0, 101, 10):
        tr.match(float(s), 0.0, 10.0, 1.0)
    m = tr.match(110.0, 250.0, 10.0, 1.0)
    assert tr.off_route and m.distance_m == pytest.approx(100.0, abs=2.0) and m.offset_m > 200.0
    # back on the route further ahead (e.g. after a teleport): it jumps there once three
    # consecutive fixes agree, not on one
    m = tr.match(400.0, 0.0, 10.0, 1.0)
    assert tr.off_route and m.distance_m == pytest.approx(100.0, abs=2.0)
    tr.match(410.0, 0.0, 10.0, 1.0)
    m = tr.match(420.0, 0.0, 10.0, 1.0)
    assert not tr.off_route and tr.jumped and m.distance_m == pytest.approx(420.0)


def test_one_outlier_near_the_other_pass_does_not_move_the_bus():
    r = out_and_back(lane_offset_m=60.0)  # the return pass 60 m away, beyond off_route_m
    tr = RouteTracker(r, off_route_m=40.0)
    for s in range(0, 201, 10):
        tr.match(float(s), 0.0, 10.0, 1.0)
    m = tr.match(210.0, 58.0, 10.0, 1.0)  # one wild fix right on the return pass
    assert tr.off_route and not tr.jumped and m.distance_m < 215.0
    m = tr.match(220.0, 0.0, 10.0, 1.0)
    assert not tr.off_route and m.distance_m == pytest.approx(220.0, abs=1.0)


def test_tracker_rejects_bad_options():
    with pytest.raises(ecp.InputError, match="gps_noise_m"):
        RouteTracker(out_and_back(), gps_noise_m=float("nan"))
