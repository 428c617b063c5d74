"""The paper mode with what the paper's bus had (issue 11, item 8): acceleration limits fitted
to the bus's own driving, and the loss map with its known regeneration limit."""
import numpy as np
import pytest

from ecp.errors import InputError
from ecp.loss import DEFAULT_LOSS_MAP
from ecp.metrics import wape_at_points_percent
from ecp.online import OnlineECP
from ecp.params import BusParams
from ecp.online import ECPEstimate
from ecp.prediction import (PAPER, PAPER_FITTED, PAPER_FITTED_DRIVER, DriverLimits, OnlineModes,
                            TripSeries,
                            fit, fit_driver_limits, fit_line, fitted_params, prediction_mode,
                            phase_accelerations_mps2)
from ecp.prediction.driver_fit import MIN_PHASE_SAMPLES
from ecp.replay import replay_trace
from ecp.synthetic import drive_trace, paper_like_route

ROUTE = paper_like_route()
#: a bus that accelerates more gently and brakes harder than Table I, and whose inverter takes
#: at most 60 kW back (the rest goes to the friction brakes)
REGEN_W = 60e3
TRUE = BusParams(accel_limit_mps2=0.6, decel_limit_mps2=-1.3,
                 loss=DEFAULT_LOSS_MAP.with_regen_limit(REGEN_W))


def recorded(seed: int, true: BusParams = TRUE) -> tuple[TripSeries, np.ndarray]:
    """A trip of the bus as its operator records it (paper ECP outputs); and true distance."""
    tr = drive_trace(ROUTE, true, seed=seed, ecas_bias=0.0)
    est = replay_trace(ROUTE, tr)
    rec = TripSeries("L", est["time_s"].to_numpy(), est["distance_m"].to_numpy(),
                     est["speed_mps"].to_numpy(), est["mass_kg"].to_numpy(),
                     est["energy_consumed_j"].to_numpy(), est["energy_trip_j"].to_numpy(),
                     est["time_remaining_s"].to_numpy(), 0.0, group=f"day{seed}")
    return rec, tr["distance_m"].to_numpy()


def test_the_fit_recovers_the_drivers_limits():
    trips = [recorded(s)[0] for s in (1, 2)]
    got = fit_driver_limits([(r.time_s, r.speed_mps) for r in trips])
    assert got.accel_limit_mps2 == pytest.approx(0.6, rel=0.05)
    # not every braking phase is at the limit (a corner's or a speed limit's envelope can be
    # gentler): the mean of the braking samples is a little below it
    assert -1.3 <= got.decel_limit_mps2 < -1.15
    assert got.n_accel_samples > 100 and got.n_decel_samples > 50


def test_too_few_samples_keep_table_one():
    t = np.arange(10.0)
    v = np.minimum(t, 5.0)  # 1 m/s^2 for 5 s: fewer than MIN_PHASE_SAMPLES samples
    got = fit_driver_limits([(t, v)])
    assert (got.accel_limit_mps2, got.decel_limit_mps2) == (0.9, -0.8)
    assert (got.n_accel_samples, got.n_decel_samples) == (0, 0)
    assert fit_driver_limits([]).accel_limit_mps2 == 0.9
    long_t = np.arange(4.0 * MIN_PHASE_SAMPLES)
    ramp = np.concatenate([np.arange(2 * MIN_PHASE_SAMPLES) * 0.5,
                           np.arange(2 * MIN_PHASE_SAMPLES)[::-1] * 0.5])
    assert fit_driver_limits([(long_t, ramp)]).accel_limit_mps2 == pytest.approx(0.5)


def test_phases_leave_out_standstill_and_their_ends():
    up, down = phase_accelerations_mps2(np.arange(9.0), [0, 0, 1, 2, 3, 3, 2, 1, 0])
    # 0 -> 1: stands before (its back difference is 0); 3 -> 3: a phase's end
    assert up.tolist() == [1.0, 1.0] and down.tolist() == [-1.0, -1.0]


@pytest.mark.parametrize("call, message", [
    (lambda: phase_accelerations_mps2([0, 1, 1], [0, 1, 2]), "strictly increasing"),
    (lambda: phase_accelerations_mps2([0, 1, 2], [0, 1, 2], threshold_mps2=-1), "threshold_mps2"),
    (lambda: phase_accelerations_mps2([0, 1, 2], [0, np.nan, 2]), "finite"),
    (lambda: phase_accelerations_mps2([0, 1, 2], [0, 1]), "one length"),
    (lambda: fit_driver_limits([], threshold_mps2=0.0), "threshold_mps2"),
    (lambda: fit_driver_limits([], min_samples=0), "min_samples"),
    (lambda: DriverLimits(0.9, 0.8), "decel_limit_mps2"),
    (lambda: DriverLimits(-0.1, -0.8), "accel_limit_mps2"),
])
def test_bad_inputs_raise_one_input_error(call, message):
    with pytest.raises(InputError, match=message):
        call()


def test_with_table_one_the_refit_is_the_buses_own_ecp():
    """Fed Table I's limits and loss map, the re-run ECP gives what the bus's ECP gave."""
    rec, _ = recorded(3, BusParams())
    model = fit_line(ROUTE, [rec])
    model.fitted_ecp = OnlineECP(ROUTE, BusParams())
    e, t = PAPER_FITTED.predict(model, rec.samples())
    # on a route point (to rounding) the bus's tracker may have named the segment before it
    gap = np.abs(rec.distance_m[:, None] - model.point_m[None, :]).min(axis=1)
    off = gap > 1e-6
    assert off.mean() > 0.98
    np.testing.assert_allclose(e[off], rec.energy_trip_j[off], rtol=1e-9, atol=1.0)
    np.testing.assert_allclose(t[off], rec.time_remaining_s[off], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(e, rec.energy_trip_j, rtol=1e-3)


def test_fitted_params_keep_the_rest_of_table_one():
    p = fitted_params(DriverLimits(0.7, -1.1), 90e3)
    assert (p.accel_limit_mps2, p.decel_limit_mps2) == (0.7, -1.1)
    assert (p.rolling_coef, p.aero_coef_kg_per_m) == (0.007, 3.36)
    # regeneration beyond 90 kW is loss, motoring is unchanged
    assert -(15.0 * -12e3 + float(p.loss(15.0, -12e3))) == pytest.approx(90e3)  # 180 kW braking
    assert float(p.loss(15.0, 8e3)) == pytest.approx(float(DEFAULT_LOSS_MAP(15.0, 8e3)))
    assert fitted_params(DriverLimits(0.7, -1.1)).loss is DEFAULT_LOSS_MAP
    assert prediction_mode("paper_fitted") is PAPER_FITTED and PAPER_FITTED.learns


def test_the_fitted_mode_beats_table_one_on_a_bus_unlike_it():
    """History of three days teaches the driver; the regeneration limit is the operator's."""
    history = [recorded(s)[0] for s in (1, 2, 3)]
    rec, d_true = recorded(9)
    models = fit(lambda line: ROUTE, history, regen_limit_w=REGEN_W)
    model = models.lines["L"]
    points = ROUTE.distance_m - ROUTE.distance_m[0]
    final = rec.final_traction_j

    def wape(mode):
        return wape_at_points_percent(points, d_true, mode.predict(model, rec.samples())[0], final)

    paper, fitted, driver_only = wape(PAPER), wape(PAPER_FITTED), wape(PAPER_FITTED_DRIVER)
    assert paper > 5.0  # Table I and no regeneration limit miss this bus
    assert fitted < 0.3 * paper, (paper, fitted)
    # measured: 11.2 % Table I, 0.4 % fitted, 10.9 % the driver alone: without the limit,
    # harder braking costs the model little (it regenerates it all)
    assert fitted < driver_only < paper
    assert models.quantiles_of(PAPER_FITTED, "traction") is not None  # it has a P10/P90 too


def test_on_line_the_fitted_mode_learns_from_the_days_trips():
    """In a service day: the same mode, taught trip by trip, at the departure of a new trip."""
    online = OnlineModes("paper_fitted", lambda line: ROUTE, regen_limit_w=REGEN_W)
    rec, _ = recorded(9)
    k = 5  # a few samples in, moving
    est = ECPEstimate(float(rec.time_s[k]), 0, float(rec.distance_m[k]), 0.0,
                      float(rec.speed_mps[k]), float(rec.mass_kg[k]),
                      float(rec.energy_consumed_j[k]), 0.0, float(rec.energy_trip_j[k]),
                      float(rec.time_remaining_s[k]), 0)
    before = online.predict("L", est, 0.0, 0.0).energy_trip_traction_j
    assert before == pytest.approx(rec.energy_trip_j[k])  # nothing learned: the paper's
    for s in (1, 2):
        online.trip_done(recorded(s)[0])
    after = online.predict("L", est, 0.0, 0.0).energy_trip_traction_j
    final = rec.final_traction_j
    assert abs(after - final) < 0.3 * abs(before - final), (before, after, final)
