"""The on-line predictor: eqs. (14)-(15), the processed ECAS mass, and the paper's Fig. 7
behaviour on a drive along the paper-like route."""
import math

import numpy as np
import pytest

import ecp
from ecp import ECPFlag
from ecp.replay import replay_trace, trip_wape_percent
from ecp.synthetic import Slowdown, drive_trace, paper_like_route, graded_route

P = ecp.BusParams()


@pytest.fixture(scope="module")
def route():
    return paper_like_route()


def feed(o, t, lon, lat, v=0.0, u=650.0, i=0.0, m=15000.0, still=True, kneel=False, pedal=False):
    return o.update(t, lon, lat, v, u, i, m, still, kneel, pedal)


def test_consumed_energy_is_the_trapezoid_of_u_times_i(route):
    o = ecp.OnlineECP(route, P)
    lon, lat = float(route.lon_deg[0]), float(route.lat_deg[0])
    currents = [0.0, 100.0, 300.0, 300.0, -50.0]
    for k, cur in enumerate(currents):
        est = feed(o, 0.5 * k, lon, lat, i=cur)
    p = 650.0 * np.array(currents)
    assert est.energy_consumed_j == pytest.approx(np.trapezoid(p, dx=0.5), rel=1e-12)
    assert est.energy_trip_j == pytest.approx(est.energy_consumed_j + est.energy_remaining_j)


def test_processed_ecas_mass_registers_only_when_allowed(route):
    o = ecp.OnlineECP(route, P)
    lon, lat = float(route.lon_deg[0]), float(route.lat_deg[0])
    assert feed(o, 0, lon, lat, m=15000.0).mass_kg == 15000.0
    assert feed(o, 1, lon, lat, m=11000.0, kneel=True).mass_kg == 15000.0  # kneeled: held
    assert feed(o, 2, lon, lat, m=17000.0, still=False, v=2.0).mass_kg == 15000.0  # moving
    assert feed(o, 3, lon, lat, m=16000.0, pedal=True).mass_kg == 15000.0  # pedal pressed
    assert feed(o, 4, lon, lat, m=15500.0).mass_kg == 15500.0  # registers again


def test_bad_inputs_are_flagged_and_held(route):
    o = ecp.OnlineECP(route, P, initial_mass_kg=15000.0)
    lon, lat = float(route.lon_deg[0]), float(route.lat_deg[0])
    feed(o, 0, lon, lat, i=10.0)
    est = o.update(1.0, math.nan, lat, math.nan, math.nan, 10.0, 15000.0, True)
    assert est.flag_bits & ECPFlag.BAD_GPS and est.flag_bits & ECPFlag.BAD_SPEED
    assert est.flag_bits & ECPFlag.BAD_POWER
    assert est.energy_consumed_j == pytest.approx(6500.0)  # last good power held
    assert math.isfinite(est.energy_trip_j)
    est = feed(o, 1.0, lon, lat)
    assert est.flag_bits & ECPFlag.BAD_TIME  # time did not advance


def test_online_equals_the_full_profile_prediction(route):
    o = ecp.OnlineECP(route, P, initial_mass_kg=16000.0)
    for index, speed in [(0, 0.0), (10, 5.0), (400, 13.0), (423, 1.0), (424, 0.0), (700, 20.0),
                         (1283, 0.5)]:
        prof = ecp.predict_velocity(route, index, speed, P)
        full = ecp.remaining_energy_j(prof, 16000.0, P)
        energy, time_left = o.remaining(index, speed, 16000.0)
        assert energy == pytest.approx(full, rel=1e-9, abs=1e-6)
        assert time_left == pytest.approx(prof.time_s[-1], rel=1e-9, abs=1e-9)  # eq. (8)


def test_paper_fig7_behaviour(route):
    """After an unexpected deceleration E_trip rises; near the end E_trip < E_consumed."""
    trace = drive_trace(route, P, mass_kg=15000.0, slowdowns=[Slowdown(2450.0, 2550.0, 3.0)])
    est = replay_trace(route, trace, P)
    d = est["distance_m"].to_numpy()
    e_trip = est["energy_trip_j"].to_numpy()
    before = e_trip[np.searchsorted(d, 2300.0)]  # before the driver starts braking
    during = e_trip[(d > 2400.0) & (d < 2550.0)]
    assert during.max() > before * 1.005  # the re-acceleration it will need is now predicted
    final = est["energy_consumed_j"].iloc[-1]
    # the final regenerative braking is already counted: E_remaining < 0 while braking in
    braking = (d > route.length_m - 80.0) & (d < route.length_m - 5.0)
    assert np.any(est["energy_remaining_j"].to_numpy()[braking] < 0.0)
    assert np.all(est["energy_trip_j"].to_numpy()[braking] < est["energy_consumed_j"].to_numpy()[braking])
    assert est["energy_trip_j"].iloc[-1] == pytest.approx(final, rel=1e-9)
    # same model, same driver except the slowdown: the prediction is good, WAPE below 2 %
    assert trip_wape_percent(est, route) < 2.0
    assert not np.any(est["flag_bits"].to_numpy() & int(ECPFlag.OFF_ROUTE | ECPFlag.BAD_GPS))


def test_a_bus_that_leaves_its_route_is_flagged(route):
    o = ecp.OnlineECP(route, P, initial_mass_kg=15000.0)
    lon, lat = float(route.lon_deg[0]), float(route.lat_deg[0])
    feed(o, 0, lon, lat)
    est = feed(o, 1, lon + 0.01, lat + 0.01)  # 1.3 km from here, 322 m from the nearest route part
    assert est.flag_bits & ECPFlag.OFF_ROUTE and est.offset_m > 300.0 and est.point_index == 0


def _eager_remaining(o, index, speed_mps, mass_kg):
    """E_remaining and the time to the end from a point, speed and mass, the eager way: the
    whole suffix and rolling force of its mass in one pass (:func:`ecp._kernels.free_suffix`)
    and the reference kernel :func:`ecp._kernels.remaining_energy`."""
    from ecp import _kernels
    from ecp.params import GRAVITY_MPS2
    p, t = o.params, o.tables
    if index >= t.d_m.size - 1:
        return 0.0, 0.0
    suffix, roll = _kernels.free_suffix(*o._free_kinematics, float(mass_kg),
                                        p.effective_mass_factor, p.aero_coef_kg_per_m,
                                        p.rolling_coef, GRAVITY_MPS2, p.aux_power_w,
                                        *o._kernel_loss)
    return _kernels.remaining_energy(t.d_m, t.seg_len_m, t.q_m2ps2, t.backward_m2ps2,
                                     t.forward_m2ps2, o._triangle_s, roll, suffix, o._suffix_time,
                                     t.accel2_mps2, index, speed_mps,
                                     p.effective_mass_factor * mass_kg,
                                     p.aero_coef_kg_per_m, p.aux_power_w, *o._kernel_loss)


def _bits(values):
    return np.asarray(values, float).view(np.int64)


@pytest.mark.parametrize("graded", [False, True])
def test_partial_suffix_and_packed_kernels_equal_the_eager_ones_bit_for_bit(route, graded):
    """An update fills a new mass's suffix sums only from its matched point on and reads the
    route's tables as rows of one array (issue 15): at every step of a drive whose bus
    registers a new noisy ECAS weight at every standing step (as the plant's sensor does), on
    a flat and on a graded route, its E_remaining and time to the end are the bits of the
    eager computation; and a suffix filled late from a far point, then extended backwards,
    equals one filled in one pass."""
    if graded:
        route = graded_route(route)
    trace = drive_trace(route, P, slowdowns=[Slowdown(2000.0, 2300.0, 3.0)], dwell_s=30.0, seed=3)
    rng = np.random.default_rng(5)
    still = trace["standstill"].to_numpy(bool)
    trace.loc[still, "mass_ecas_kg"] += rng.normal(0.0, 40.0, int(still.sum()))
    o = ecp.OnlineECP(route, P)
    got, want = [], []
    for row in trace.itertuples(index=False):
        est = o.update(row.time_s, row.lon_deg, row.lat_deg, row.speed_mps, row.voltage_v,
                       row.current_a, row.mass_ecas_kg, row.standstill, row.kneeling,
                       row.pedal_pressed)
        got.append((est.energy_remaining_j, est.time_remaining_s))
        want.append(_eager_remaining(o, est.point_index, est.speed_mps, est.mass_kg))
    assert len({e for e in trace["mass_ecas_kg"][still]}) > 40  # many masses, each filled late
    np.testing.assert_array_equal(_bits(got), _bits(want))
    late = ecp.OnlineECP(route, P)
    far = route.n_points - 40
    late.remaining(far, 5.0, 15321.5)  # fills the sums from point `far` only
    for k in (far - 1, 700, 3, 0):  # each extends them backwards
        np.testing.assert_array_equal(_bits(late.remaining(k, 4.0, 15321.5)),
                                      _bits(_eager_remaining(late, k, 4.0, 15321.5)))
    eager = ecp.OnlineECP(route, P).free_suffix_energy_j(15321.5)
    np.testing.assert_array_equal(_bits(late.free_suffix_energy_j(15321.5)), _bits(eager))
