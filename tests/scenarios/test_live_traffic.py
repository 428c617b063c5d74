"""Live probe speeds to congestion delay, on hand-made polls with hand-computed delays."""
import numpy as np
import pandas as pd
import pytest

from ecp.errors import InputError
from scenarios.live_traffic import LineEdges, LiveTraffic, usual_bus_times_s, usual_speeds_mps

EDGES = ("a", "b", "c")
LINE = LineEdges(np.array([0, 1, 2]), np.array([0.0, 100.0, 200.0]), 300.0)


def polls(rows):
    """rows: (time_s, edge_id, speed_mps, vehicles)"""
    return pd.DataFrame(rows, columns=["time_s", "edge_id", "speed_mps", "vehicles"])


def test_usual_speeds_are_vehicle_weighted_and_nan_where_never_seen():
    p = polls([(0, "a", 10.0, 1), (30, "a", 4.0, 2), (0, "b", np.nan, 0), (30, "b", np.nan, 0)])
    u = usual_speeds_mps(p, EDGES)
    assert u[0] == pytest.approx((10 + 2 * 4) / 3) and np.isnan(u[1]) and np.isnan(u[2])


def test_a_slow_edge_ahead_delays_the_bus_until_it_has_passed_it():
    live = LiveTraffic(EDGES, {"L": LINE}, np.array([10.0, 10.0, 10.0]), {"L": np.array([20.0, 30.0, 40.0])})
    # edge b at half its usual speed, with 3 vehicles (above the 2-vehicle noise floor); a, c
    # have one vehicle only: their readings do not count
    rep = live.replay(polls([(100, "a", 2.0, 1), (100, "b", 5.0, 3), (100, "c", 1.0, 1)]))
    d = rep.delay_series("L", [0.0, 150.0, 250.0, 0.0], [100.0, 100.0, 100.0, 50.0])
    # ratio 2 on b: 30 s x (2 - 1) ahead at 0 m, half of it at 150 m, none past b; before the
    # first poll there is no live data
    np.testing.assert_allclose(d, [30.0, 15.0, 0.0, 0.0], atol=1e-9)
    # on-line, poll by poll, the same
    assert live.delay_s("L", 0.0) == 0.0  # a replay leaves the live object as it was
    live.update(100.0, np.array([2.0, 5.0, 1.0]), np.array([1, 3, 1]))
    assert live.delay_s("L", 0.0) == pytest.approx(30.0)
    assert live.delay_s("unknown line", 0.0) == 0.0


def test_usual_bus_times_take_the_median_and_refuse_trips_that_do_not_cover_the_route():
    d = np.array([0.0, 100.0, 200.0, 300.0])
    trips = [(d, np.array([0.0, 10.0, 30.0, 60.0])), (d, np.array([0.0, 20.0, 40.0, 50.0])),
             (d, np.array([0.0, 30.0, 50.0, 70.0]))]
    np.testing.assert_allclose(usual_bus_times_s(LINE, trips), [20.0, 20.0, 20.0])
    with pytest.raises(InputError, match="no recent trip covers the route"):
        usual_bus_times_s(LINE, [(np.array([0.0, 100.0]), np.array([0.0, 10.0]))])


def test_replays_of_two_runs_do_not_share_state():
    live = LiveTraffic(EDGES, {"L": LINE}, np.array([10.0, 10.0, 10.0]), {"L": np.array([20.0, 30.0, 40.0])})
    first = live.replay(polls([(500, "b", 5.0, 3)]))
    second = live.replay(polls([(100, "b", 10.0, 3)]))  # an earlier clock: another run
    assert first.delay_series("L", [0.0], [500.0])[0] == pytest.approx(30.0)
    assert second.delay_series("L", [0.0], [100.0])[0] == pytest.approx(0.0)
