"""Prediction modes on replayed trips of the paper-like route: a signal the ECP does not know
(the bus stands there on every trip) and dwell the ECP does not predict."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ecp
from ecp.errors import InputError
from ecp.metrics import wape_at_points_percent
from ecp.replay import replay_trace
from ecp.synthetic import drive_trace, paper_like_route
from ecp.prediction import (PREDICTION_MODES, ComposedMode, LearnedScale, LiveDelay,
                            LoadAndDwellAhead, PredictionMode, Samples, prediction_mode, register,
                            with_step)
from scenarios.modes import MIN_INTERVAL_TRIPS, OnlineModes, TripSeries, battery_j, fit

ROUTE = paper_like_route()
SIGNAL_M = 0.5 * ROUTE.length_m  # between the two intermediate stops
AUX_W = 10e3
DWELL_S = 30.0


def _with_signal(route):
    d = route.distance_m - route.distance_m[0]
    stop = route.is_stop.copy()
    stop[int(np.searchsorted(d, SIGNAL_M))] = True
    return ecp.Route(route.distance_m, route.speed_limit_mps, route.curvature_per_m, stop,
                     x_m=route.x_m, y_m=route.y_m, projection=route.projection, name=route.name)


DRIVEN = _with_signal(ROUTE)


def trip(seed: int, group: str = "") -> tuple[TripSeries, np.ndarray]:
    """A trip that stands at the signal and dwells DWELL_S at every stop; (series, true distance)."""
    tr = drive_trace(DRIVEN, dwell_s=DWELL_S, seed=seed, ecas_bias=0.0)  # errors: the signal only
    est = replay_trace(ROUTE, tr)
    rec = TripSeries("L", est["time_s"].to_numpy(), est["distance_m"].to_numpy(),
                     est["speed_mps"].to_numpy(), est["mass_kg"].to_numpy(),
                     est["energy_consumed_j"].to_numpy(), est["energy_trip_j"].to_numpy(),
                     est["time_remaining_s"].to_numpy(), AUX_W, group=group)
    return rec, tr["distance_m"].to_numpy()


@pytest.fixture(scope="module")
def learned():
    history = [trip(seed, group=f"day{seed}")[0] for seed in range(1, 5)]
    return fit(lambda line: ROUTE, history), trip(99)


def series(rec, mode, model):
    """A mode's (traction E_trip, remaining time) along a recorded trip."""
    return prediction_mode(mode).predict(model, rec.samples())


def _wape(pred, rec, d_true, final):
    return wape_at_points_percent(ROUTE.distance_m - ROUTE.distance_m[0], d_true, pred, final)


def test_traffic_aware_learns_the_signal_and_beats_the_paper(learned):
    models, (rec, d) = learned
    paper = _wape(series(rec, "paper", models.lines["L"])[0], rec, d, rec.final_traction_j)
    aware = _wape(series(rec, "traffic_aware", models.lines["L"])[0], rec, d, rec.final_traction_j)
    # measured: paper 0.65 %, traffic_aware 0.22 % (the stop at the signal costs ~0.8 % of the
    # trip: the synthetic bus regenerates without limit)
    assert aware < 0.6 * paper


def test_dwell_aux_predicts_the_remaining_time_and_the_battery_energy(learned):
    models, (rec, d) = learned
    t_paper = series(rec, "paper", models.lines["L"])[1]
    t_dwell = series(rec, "dwell_aux", models.lines["L"])[1]
    true_left = rec.time_s[-1] - rec.time_s
    # at departure two intermediate stops (2 x 30 s) lie ahead that the paper ECP does not know
    assert t_dwell[0] - t_paper[0] == pytest.approx(2 * DWELL_S, abs=3.0)
    assert abs(t_dwell[0] - true_left[0]) < abs(t_paper[0] - true_left[0])
    wapes = {}
    for mode in ("paper", "dwell_aux", "calibrated"):
        e, t = series(rec, mode, models.lines["L"])
        wapes[mode] = _wape(battery_j(rec.elapsed_s, AUX_W, e, t), rec, d, rec.final_battery_j)
    # measured (battery basis, 10 kW aux): paper 3.5 %, dwell_aux 1.8 %, calibrated 0.17 %
    assert wapes["dwell_aux"] < 0.7 * wapes["paper"] and wapes["calibrated"] < 0.2 * wapes["paper"]


def test_the_interval_is_cross_fitted_and_covers_a_new_trip(learned):
    models, (rec, _) = learned
    assert models.n_calibration == 4  # one trip per day, each scored by the other three days
    e, t = series(rec, "calibrated", models.lines["L"])
    lo, hi = models.interval("calibrated", "traction", e, np.zeros(1))
    assert lo[0] <= rec.final_traction_j <= hi[0] * 1.001


def test_online_modes_learn_prequentially():
    online = OnlineModes("calibrated", lambda line: ROUTE)
    first, _ = trip(1)
    est = ecp.online.ECPEstimate(0.0, 0, 0.0, 0.0, 0.0, float(first.mass_kg[0]), 0.0,
                                 float(first.energy_trip_j[0]), float(first.energy_trip_j[0]),
                                 float(first.time_remaining_s[0]), 0)
    before = online.predict("L", est, 0.0, AUX_W)
    assert before.energy_trip_p90_j is None  # nothing learned yet: no interval, paper values
    assert before.energy_trip_j == pytest.approx(first.energy_trip_j[0] + AUX_W * first.time_remaining_s[0])
    for seed in range(1, MIN_INTERVAL_TRIPS + 2):
        online.trip_done(trip(seed)[0])
    after = online.predict("L", est, 0.0, AUX_W)
    # the learned signal stop and the dwell ahead raise the prediction; now there is a P90
    assert after.energy_trip_j > before.energy_trip_j
    assert after.time_remaining_s > before.time_remaining_s + 2 * DWELL_S - 3.0
    assert after.energy_trip_p90_j is not None and after.energy_trip_p90_j >= 0.95 * after.energy_trip_j
    assert online.models.n_calibration == MIN_INTERVAL_TRIPS + 1


def test_bad_input_is_named():
    rec, _ = trip(1)
    with pytest.raises(InputError, match="prediction mode 'oracle' unknown"):
        OnlineModes("oracle", lambda line: ROUTE)
    with pytest.raises(InputError, match="no adaptive ECP columns"):
        series(rec, "adaptive", None)
    with pytest.raises(InputError, match="TripSeries.speed_mps"):
        TripSeries("L", rec.time_s, rec.distance_m, rec.speed_mps[:-1], rec.mass_kg,
                   rec.energy_consumed_j, rec.energy_trip_j, rec.time_remaining_s, AUX_W)
    with pytest.raises(InputError, match="aux_power_w"):
        TripSeries("L", rec.time_s, rec.distance_m, rec.speed_mps, rec.mass_kg,
                   rec.energy_consumed_j, rec.energy_trip_j, rec.time_remaining_s, float("nan"))
    # a line without past trips: the learned modes give the paper's values
    e, t = series(rec, "calibrated", None)
    np.testing.assert_array_equal(e, rec.energy_trip_j)
    with pytest.raises(InputError, match="registered already"):
        register(ComposedMode("paper"))


def test_the_registry_holds_the_modes_as_compositions():
    assert PREDICTION_MODES == ("paper", "traffic_aware", "adaptive", "dwell_aux", "calibrated",
                                "paper_fitted")
    cal = prediction_mode("calibrated")
    ta, dw = prediction_mode("traffic_aware"), prediction_mode("dwell_aux")
    assert cal.steps == dw.steps + ta.steps + (LearnedScale(),)
    assert [m.learns for m in map(prediction_mode, PREDICTION_MODES)] == [False, True, False, True,
                                                                          True, True]
    assert prediction_mode("adaptive").ecp_variant == "adaptive"


def _one(x: Samples, k: int) -> Samples:
    return Samples(*(v if isinstance(v, str) or v is None else v[k:k + 1] for v in x))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 1.05), st.floats(0.0, 20.0), st.floats(11000.0, 19000.0),
                          st.floats(0.0, 1.0), st.floats(0.5, 1.5), st.floats(0.0, 2000.0)),
                min_size=1, max_size=12),
       st.sampled_from(["traffic_aware", "dwell_aux", "calibrated"]))
def test_one_sample_is_the_vector_path_at_that_sample(learned, rows, mode):
    """The on-line path (one sample) and the evaluation's (a whole series) are one code path:
    each sample alone gives what it gives inside a random series (masses, speeds, places)."""
    models, _ = learned
    model = models.lines["L"]
    f, v, m, share, ratio, t_left = (np.array(c, float) for c in zip(*rows))
    d = f * ROUTE.length_m
    consumed = 4e6 * share
    x = Samples("L", d, v, m, consumed, consumed + 4e6 * ratio, t_left)
    e, t = series_of(mode, model, x)
    for k in range(d.size):
        e1, t1 = series_of(mode, model, _one(x, k))
        assert e1[0] == pytest.approx(e[k], rel=1e-9, abs=1e-6)
        assert t1[0] == pytest.approx(t[k], rel=1e-9, abs=1e-9)


def series_of(mode, model, x):
    return prediction_mode(mode).predict(model, x)


@pytest.mark.parametrize("mode", ["traffic_aware", "dwell_aux", "calibrated"])
def test_the_online_prediction_equals_the_series(learned, mode):
    models, (rec, _) = learned
    online = OnlineModes(mode, lambda line: ROUTE, models=models)
    e, t = series(rec, mode, models.lines["L"])
    b = battery_j(rec.elapsed_s, AUX_W, e, t)
    for k in range(0, rec.time_s.size, 97):
        est = ecp.online.ECPEstimate(float(rec.time_s[k]), 0, float(rec.distance_m[k]), 0.0,
                                     float(rec.speed_mps[k]), float(rec.mass_kg[k]),
                                     float(rec.energy_consumed_j[k]), 0.0,
                                     float(rec.energy_trip_j[k]), float(rec.time_remaining_s[k]), 0)
        p = online.predict("L", est, float(rec.elapsed_s[k]), AUX_W)
        assert p.energy_trip_traction_j == pytest.approx(e[k], rel=1e-9)
        assert p.energy_trip_j == pytest.approx(b[k], rel=1e-9)
        assert p.time_remaining_s == pytest.approx(t[k], rel=1e-9)


def test_a_mode_composed_from_the_steps_is_one_object_away():
    """A new mode needs no string test anywhere: dwell and scale, without the signal stops."""
    rec, _ = trip(1)
    mode = ComposedMode("dwell_scaled", (LoadAndDwellAhead(), LearnedScale()))
    models = fit(lambda line: ROUTE, [trip(s, group=f"d{s}")[0] for s in range(1, 4)],
                 interval_modes=[mode])
    e, _ = mode.predict(models.lines["L"], rec.samples())
    e_dwell, _ = series(rec, "dwell_aux", models.lines["L"])
    np.testing.assert_allclose(e, models.lines["L"].scale.apply(rec.energy_consumed_j, e_dwell))
    assert models.interval(mode, "traction", e, np.zeros(1)) is not None

    class Halved:  # a mode that is not a chain of steps satisfies the protocol alone
        name, ecp_variant, learns, takes_live_delay = "halved", "paper", False, True

        def predict(self, model, x):
            return 0.5 * x.energy_trip_j, x.time_remaining_s

    assert isinstance(Halved(), PredictionMode)
    late = with_step(Halved(), LiveDelay(lambda x: np.full(x.distance_m.size, 60.0)))
    e, t = late.predict(None, rec.samples())
    np.testing.assert_allclose(e, 0.5 * rec.energy_trip_j)
    np.testing.assert_allclose(t, rec.time_remaining_s + 60.0)
    assert late.name == "halved" and late.takes_live_delay


def test_the_tabled_mass_sensitivity_is_close_to_the_ecp_recomputed():
    from ecp.dwell import free_mass_sensitivity_j_per_kg, mass_sensitivity_j_per_kg

    online = ecp.OnlineECP(ROUTE)
    worst = 0.0
    for index in range(0, ROUTE.n_points - 200, 50):
        for v in (0.0, 8.0, 14.0):
            full = mass_sensitivity_j_per_kg(online, index, v, 15000.0)
            tab = free_mass_sensitivity_j_per_kg(online, index, 15000.0, speed_mps=v)
            worst = max(worst, abs(tab - full) / abs(full))
    # measured: 6.1 % at most (the head the bus's speed shapes beyond its kinetic energy)
    assert worst < 0.065


def test_online_modes_add_the_live_congestion_delay():
    from scenarios.live_traffic import LineEdges, LiveTraffic

    length = ROUTE.length_m
    edges = LineEdges(np.array([0, 1, 2]), np.array([0.0, length / 3, 2 * length / 3]), length)
    live = LiveTraffic(("a", "b", "c"), {"L": edges}, None, {})
    online = OnlineModes("traffic_aware", lambda line: ROUTE, live=live)
    rec, _ = trip(1)
    online.trip_done(rec)  # the line's usual time per edge comes from its trips
    usual = live.delays["L"].usual_bus_time_s
    assert usual.sum() == pytest.approx(rec.time_s[-1] - rec.time_s[0], rel=0.02)
    est = ecp.online.ECPEstimate(0.0, 0, 0.0, 0.0, 0.0, 15000.0, 0.0, 4e6, 4e6, 600.0, 0)
    before = online.predict("L", est, 0.0, AUX_W)
    # usual speeds on every edge, then the last edge at half of it with 5 vehicles
    live.update(0.0, np.array([10.0, 10.0, 10.0]), np.array([5, 5, 5]))
    live.update(1800.0, np.array([10.0, 10.0, 5.0]), np.array([5, 5, 5]))
    after = online.predict("L", est, 0.0, AUX_W)
    delay = after.time_remaining_s - before.time_remaining_s
    assert 0.0 < delay <= usual[2] and after.energy_trip_j == pytest.approx(before.energy_trip_j + AUX_W * delay)


def test_the_caches_are_bounded_and_keyed_by_the_object():
    from ecp.cache import BoundedCache
    from ecp.prediction import paper_ecp_of
    from ecp.prediction.line_model import _PAPER_ECP, PAPER_ECPS

    cache = BoundedCache(2)
    built = []
    for key in ("a", "b", "a", "c", "b"):
        cache.get_or_build(key, lambda key=key: built.append(key) or key)
    assert built == ["a", "b", "c", "b"] and len(cache) == 2  # "b" was least recently used
    d = np.arange(21) * 10.0
    stops = np.isin(np.arange(21), [0, 20])
    routes = [ecp.Route(d, np.full(21, 10.0), np.zeros(21), stops) for _ in range(PAPER_ECPS + 1)]
    first = paper_ecp_of(routes[0])
    assert first is paper_ecp_of(routes[0]) and first.route is routes[0]
    for r in routes[1:]:
        paper_ecp_of(r)
    assert len(_PAPER_ECP) == PAPER_ECPS and paper_ecp_of(routes[0]) is not first  # evicted
    online = ecp.OnlineECP(ROUTE)
    with pytest.raises(ValueError):
        online.free_speed_mps[0] = 1.0  # a read-only view of the ECP's table
    np.testing.assert_array_equal(online.free_suffix_energy_j(15000.0)[-1], 0.0)
