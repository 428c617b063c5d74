"""The trip's own pace (issue 11): the remaining time of a trip slower than the line's usual
trips, and the auxiliary energy over it, with hand-checkable numbers."""
import numpy as np
import pytest

import ecp
from ecp.dwell import StopHistory
from ecp.history import LineHistory
from ecp.prediction import (CALIBRATED, CALIBRATED_PACED, OnlineModes, OwnPace, Samples,
                            TripSeries, battery_j, fit_line, pace_ratio, paper_ecp_of)
from ecp.prediction.line_model import LineModel, usual_elapsed_s
from ecp.synthetic import paper_like_route

ROUTE = paper_like_route()
POINTS = ROUTE.distance_m - ROUTE.distance_m[0]
AUX_W = 10e3  # the auxiliary power the bus measures [W]


def _model(usual_mps: float) -> LineModel:
    """A line model whose usual trips drove the route at a constant ``usual_mps``."""
    return LineModel(ROUTE, LineHistory(ROUTE), StopHistory(ROUTE), None, paper_ecp_of(ROUTE),
                     usual_elapsed_s=POINTS / usual_mps)


def _at(distance_m: float, elapsed_s, remaining_s: float) -> Samples:
    one = lambda v: np.array([v], float)  # noqa: E731
    return Samples("L", one(distance_m), one(8.0), one(15000.0), one(1e6), one(4e6),
                   one(remaining_s), time_s=one(25200.0 + (elapsed_s or 0.0)),
                   elapsed_s=None if elapsed_s is None else one(elapsed_s))


def test_the_usual_elapsed_time_is_the_trips_mean_at_each_point():
    """Two trips over 1000 m at 10 and 5 m/s: 75 s to 500 m, 150 s to the end; a point past
    a trip's last sample takes that trip's last time."""
    d = np.linspace(0.0, 1000.0, 11)
    u = usual_elapsed_s(np.array([0.0, 500.0, 1000.0, 2000.0]), [(d, d / 10.0), (d, d / 5.0)])
    assert u == pytest.approx([0.0, 75.0, 150.0, 150.0])
    assert usual_elapsed_s(np.array([0.0]), []) is None


def test_the_pace_ratio_is_one_at_departure_and_grows_with_the_delay():
    # 600 s to where the usual trips took 300 s, 5 min of prior evidence: (600+300)/(300+300)
    assert pace_ratio(600.0, 300.0) == pytest.approx(1.5)
    assert pace_ratio(0.0, 0.0) == pytest.approx(1.0)
    assert pace_ratio(200.0, 300.0) == pytest.approx(500.0 / 600.0)  # ahead of the usual
    assert pace_ratio(1e6, 0.0) == pytest.approx(3.0)  # clipped
    assert pace_ratio(np.nan, 300.0) == pytest.approx(1.0)


def test_a_trip_at_half_the_usual_pace_gets_half_again_the_remaining_time():
    """Usual trips at 10 m/s reach 3000 m in 300 s; this bus took 600 s (5 m/s): the ECP's
    400 s remaining become 400 x 1.5 = 600 s, and the battery energy takes the measured
    10 kW over 600 + 600 s instead of 600 + 400 s: 12 MJ of auxiliaries, not 10 MJ."""
    model = _model(10.0)
    x = _at(3000.0, 600.0, 400.0)
    e, t = OwnPace().apply(model, x, x.energy_trip_j, x.time_remaining_s)
    assert t[0] == pytest.approx(600.0)
    assert e[0] == 4e6  # time only: the traction energy is as it was
    assert battery_j(x.elapsed_s, AUX_W, e, t)[0] - e[0] == pytest.approx(12e6)
    # at departure the trip has shown nothing: the remaining time is the ECP's
    x0 = _at(0.0, 0.0, 1200.0)
    assert OwnPace().apply(model, x0, x0.energy_trip_j, x0.time_remaining_s)[1][0] == 1200.0
    # without the elapsed time (a caller that does not know it) nothing changes
    xn = _at(3000.0, None, 400.0)
    assert OwnPace().apply(model, xn, xn.energy_trip_j, xn.time_remaining_s)[1][0] == 400.0


def _trip(mps: float, group: str) -> TripSeries:
    """A trip of the whole route at a constant ``mps``, the ECP's remaining time that of the
    same pace (what a trip recorded at that pace would show)."""
    t = np.arange(0.0, POINTS[-1] / mps, 10.0)
    d = mps * t
    left = (POINTS[-1] - d) / mps
    return TripSeries("L", 25200.0 + t, d, np.full(t.size, mps), np.full(t.size, 15000.0),
                      2e3 * d, 2e3 * d + 2e3 * (POINTS[-1] - d), left, AUX_W, group=group)


def test_the_fitted_line_learns_the_usual_elapsed_time_and_the_online_path_agrees():
    """Lines fitted on trips at 10 m/s: a trip at 5 m/s is predicted slower along the way by
    the calibrated_paced mode, the same on the on-line path (one sample, with the elapsed
    time the executor passes) as over the series; the calibrated mode is unchanged."""
    model = fit_line(ROUTE, [_trip(10.0, "a"), _trip(10.0, "b")])
    assert model.usual_elapsed_s[np.searchsorted(POINTS, 3000.0)] == pytest.approx(300.0, abs=1.0)
    slow = _trip(5.0, "c")
    e, t = CALIBRATED_PACED.predict(model, slow.samples())
    e0, t0 = CALIBRATED.predict(model, slow.samples())
    assert np.array_equal(e, e0)
    k = int(np.searchsorted(slow.distance_m, 3000.0))  # 600 s in, 3000 m: ratio 1.5
    assert t[k] / t0[k] == pytest.approx(1.5, rel=0.01)
    assert t[0] == t0[0]
    online = OnlineModes(CALIBRATED_PACED, lambda line: ROUTE)
    online.models.lines["L"] = model
    est = ecp.online.ECPEstimate(float(slow.time_s[k]), 0, float(slow.distance_m[k]), 0.0,
                                 float(slow.speed_mps[k]), float(slow.mass_kg[k]),
                                 float(slow.energy_consumed_j[k]), 0.0,
                                 float(slow.energy_trip_j[k]), float(slow.time_remaining_s[k]), 0)
    p = online.predict("L", est, float(slow.elapsed_s[k]), AUX_W)
    assert p.time_remaining_s == pytest.approx(t[k], rel=1e-9)
    assert p.energy_trip_j == pytest.approx(
        battery_j(slow.elapsed_s[k], AUX_W, e[k], t[k]), rel=1e-9)
