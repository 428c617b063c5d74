"""Route construction, validation, resampling, curvature, CSV."""
import math

import numpy as np
import pytest

import ecp
from ecp.route import curvature_from_polyline
from ecp.synthetic import paper_like_route


def simple(**over):
    kw = dict(distance_m=[0.0, 10.0, 20.0], speed_limit_mps=[10.0] * 3,
              curvature_per_m=[0.0] * 3, is_stop=[True, False, True])
    kw.update(over)
    return ecp.Route(**kw)


@pytest.mark.parametrize("over, message", [
    (dict(distance_m=[0.0]), "at least 2 points"),
    (dict(distance_m=[0.0, 10.0, 10.0]), "distance_m: not strictly increasing at point 2"),
    (dict(speed_limit_mps=[10.0, 0.0, 10.0]), "speed_limit_mps: must be > 0"),
    (dict(speed_limit_mps=[10.0, 10.0]), "speed_limit_mps: length 2 differs"),
    (dict(curvature_per_m=[0.0, float("nan"), 0.0]), "curvature_per_m: non-finite value at point 1"),
    (dict(is_stop=[True, False, False]), "last point must be a stop"),
    (dict(is_stop=[1, 2, 1]), "is_stop: values must be booleans"),
    (dict(grade=[0.0, 5.0, 0.0]), "grade: .*percent"),
    (dict(lon_deg=[5.0, 5.0, 5.0]), "lon_deg/lat_deg: give both"),
    (dict(lon_deg=[500.0] * 3, lat_deg=[51.0] * 3), "out of range"),
])
def test_validation_names_the_field(over, message):
    with pytest.raises(ecp.InputError, match=message):
        simple(**over)


def test_arrays_are_frozen():
    r = simple()
    with pytest.raises(ValueError):
        r.distance_m[0] = 5.0


def test_from_polyline_keeps_stops_and_spacing():
    x = np.array([0.0, 500.0, 500.0])
    y = np.array([0.0, 0.0, 400.0])
    r = ecp.Route.from_polyline(x, y, [10.0, 14.0, 14.0], [123.4, 500.0], spacing_m=6.8)
    assert r.length_m == pytest.approx(900.0)
    assert np.diff(r.distance_m).max() <= 6.8 + 1e-9
    np.testing.assert_allclose(r.distance_m[r.is_stop], [123.4, 500.0, 900.0], atol=1e-9)
    assert r.speed_limit_mps[0] == 10.0 and r.speed_limit_mps[-1] == 14.0
    # the 90 degree corner at 500 m reads as a peak of (pi/2) / (sqrt(2 pi) 8 m): radius 12.8 m
    k = np.argmin(np.abs(r.distance_m - 500.0))
    assert abs(r.curvature_per_m[k]) == pytest.approx((math.pi / 2) / (math.sqrt(2 * math.pi) * 8.0),
                                                      rel=0.02)
    # and the whole turn is kept: the integral of curvature over distance is pi/2
    assert np.trapezoid(r.curvature_per_m, r.distance_m) == pytest.approx(math.pi / 2, rel=0.01)
    assert r.curvature_per_m[k] > 0  # a left turn


def test_curvature_of_a_circle_and_of_a_noisy_line():
    ang = np.radians(np.arange(0, 181, 5.0))
    x, y = 50 * np.cos(ang), 50 * np.sin(ang)
    s = np.linspace(30, 127, 20)  # 3 sigma away from the ends
    np.testing.assert_allclose(curvature_from_polyline(x, y, s), 1 / 50.0, rtol=0.02)
    rng = np.random.default_rng(3)
    xs = np.arange(0, 1000, 5.0)
    ys = rng.normal(0, 0.3, xs.size)  # 30 cm jitter on a straight road
    c = curvature_from_polyline(xs, ys, np.linspace(20, 980, 100))
    assert np.max(np.abs(c)) < 0.02  # sane: radius > 50 m everywhere, v_curv > 31 km/h


def test_resample_to_the_papers_spacing():
    r = paper_like_route()
    assert r.n_points == 1285 and r.length_m == pytest.approx(8725.0)
    assert np.diff(r.distance_m).mean() == pytest.approx(6.8, abs=0.01)
    assert r.stop_indices.size == 4  # start, two intermediate stops, end
    coarse = r.resample(20.0)
    assert coarse.length_m == pytest.approx(r.length_m, rel=1e-6)
    assert np.diff(coarse.distance_m).max() <= 20.0 + 1e-9
    np.testing.assert_allclose(coarse.distance_m[coarse.is_stop], r.distance_m[r.is_stop], atol=1e-6)


def test_csv_round_trip_and_errors(tmp_path):
    r = paper_like_route()
    path = tmp_path / "r.csv"
    r.to_csv(path)
    back = ecp.Route.from_csv(path)
    np.testing.assert_array_equal(back.distance_m, r.distance_m)
    np.testing.assert_array_equal(back.is_stop, r.is_stop)
    np.testing.assert_allclose(back.x_m, r.x_m)
    bad = tmp_path / "bad.csv"
    bad.write_text("distance_m,speed_limit_mps,curvature_per_m,is_stop,colour\n0,1,0,1,red\n")
    with pytest.raises(ecp.InputError, match="unknown column 'colour'"):
        ecp.Route.from_csv(bad)
    bad.write_text("distance_m,speed_limit_mps,is_stop\n0,1,1\n")
    with pytest.raises(ecp.InputError, match="missing required column 'curvature_per_m'"):
        ecp.Route.from_csv(bad)
    bad.write_text("distance_m,speed_limit_mps,curvature_per_m,is_stop\n0,1,0,0\n5,x,0,1\n")
    with pytest.raises(ecp.InputError, match="row 3 is not a number"):
        ecp.Route.from_csv(bad)
    with pytest.raises(ecp.InputError, match="not found"):
        ecp.Route.from_csv(tmp_path / "missing.csv")


def test_gps_projection_fit_is_centimetre_exact():
    r = paper_like_route()
    lon, lat = r.lon_deg[::50], r.lat_deg[::50]
    x, y = r.projection.to_xy(lon, lat)
    fast = np.array([r.gps_to_xy(a, b) for a, b in zip(lon, lat)])
    assert np.max(np.hypot(fast[:, 0] - x, fast[:, 1] - y)) < 0.01
