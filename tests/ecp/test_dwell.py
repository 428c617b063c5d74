"""Dwell and auxiliaries mode: stop history, auxiliary power, battery energy, mass ahead."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ecp
from ecp.dwell import (StopHistory, battery_trip_energy_j, mass_corrected_remaining_j,
                       mass_sensitivity_j_per_kg, stop_calls)
from ecp.history import BUS_STOP_ZONE_M
from ecp.replay import replay_trace
from ecp.synthetic import drive_trace, paper_like_route

LENGTH_M = 2000.0


def straight(stops_m=(700.0, 1400.0), n=201):
    d = np.linspace(0.0, LENGTH_M, n)
    stop = np.isin(d, stops_m)
    stop[[0, -1]] = True
    assert stop.sum() == len(stops_m) + 2
    return ecp.Route(d, np.full(n, 50 / 3.6), np.zeros(n), stop)


def trace(calls, m0=14000.0, signals=(), signal_s=15):
    """A 1 Hz trip at 10 m/s: ``calls`` maps stop distance -> (dwell s, mass change kg); the
    bus stands the dwell there (the mass changes half-way) or passes at dwell 0. It also
    stands ``signal_s`` at each of ``signals`` (not bus stops) and at the end."""
    d, v, m = [], [], []
    x, mass = 0.0, m0
    marks = sorted([(p, "stop") for p in calls] + [(p, "signal") for p in signals]) \
        + [(LENGTH_M, "end")]
    for pos, kind in marks:
        while x < pos:
            d.append(x), v.append(10.0), m.append(mass)
            x = min(x + 10.0, pos)
        if kind == "stop":
            dwell, dm = calls[pos]
            for k in range(int(dwell)):
                if k == int(dwell) // 2:
                    mass += dm
                d.append(pos), v.append(0.0), m.append(mass)
            mass += 0.0 if dwell else dm  # passing: the processed mass cannot change
        else:
            for _ in range(signal_s):
                d.append(pos), v.append(0.0), m.append(mass)
    return np.array(d), np.array(v), np.arange(len(d), dtype=float), np.array(m)


def test_learns_known_stops_dwells_and_mass_steps():
    route = straight()
    hist = StopHistory(route)
    # trip A stops at both; trip B passes the second; both wait at a signal at 300 m
    hist.add_trip(*trace({700.0: (20, 700.0), 1400.0: (30, -350.0)}, signals=[300.0]))
    hist.add_trip(*trace({700.0: (10, 700.0), 1400.0: (0, 0.0)}, signals=[300.0]))
    tab = hist.table()
    np.testing.assert_array_equal(tab.distance_m, [700.0, 1400.0])
    np.testing.assert_array_equal(tab.n_observed, [2, 2])
    np.testing.assert_allclose(tab.stop_probability, [1.0, 0.5])
    np.testing.assert_allclose(tab.dwell_s, [15.0, 30.0])  # mean of those that stopped
    np.testing.assert_allclose(tab.mass_change_kg, [700.0, -175.0])  # mean over all trips
    # before the first zone: both stops ahead; between: the second; past it: none
    assert hist.remaining_dwell_s(0.0) == pytest.approx(15.0 + 0.5 * 30.0)
    assert hist.remaining_dwell_s(1000.0) == pytest.approx(15.0)
    assert hist.remaining_dwell_s(1400.0 - BUS_STOP_ZONE_M[0]) == 0.0  # in the zone
    assert hist.remaining_dwell_s(LENGTH_M) == 0.0
    # mean over [x, L] of m(s): m0 + 700 on 700..1400, m0 + 525 on 1400..2000
    expect = 14000.0 + (700.0 * 700.0 + 525.0 * 600.0) / 2000.0
    assert hist.mass_ahead_kg(0.0, 14000.0) == pytest.approx(expect)
    assert hist.mass_ahead_kg(1000.0, 14700.0) == pytest.approx(14700.0 - 175.0 * 600.0 / 1000.0)
    assert hist.mass_ahead_kg(LENGTH_M, 14700.0) == 14700.0
    x = [0.0, 1000.0, LENGTH_M]
    dwell = hist.remaining_dwell_series(x)
    mass = hist.mass_ahead_series(x, [14000.0, 14700.0, 14525.0])
    np.testing.assert_allclose(dwell, [30.0, 15.0, 0.0])
    np.testing.assert_allclose(mass, [expect, 14700.0 - 105.0, 14525.0])


def test_a_trip_that_misses_a_stop_zone_does_not_count_there():
    route = straight()
    d, v, t, m = trace({700.0: (20, 500.0), 1400.0: (20, 0.0)})
    cut = d < 1000.0  # the record ends between the stops
    calls = stop_calls(route, d[cut], v[cut], t[cut], m[cut])
    np.testing.assert_array_equal(calls.observed, [True, False])
    np.testing.assert_allclose(calls.dwell_s, [20.0, 0.0])
    np.testing.assert_allclose(calls.mass_change_kg, [500.0, 0.0])


def test_no_history_means_no_dwell_and_the_mass_on_board():
    hist = StopHistory(straight())
    assert hist.remaining_dwell_s(0.0) == 0.0 and hist.mass_ahead_kg(0.0, 15000.0) == 15000.0
    np.testing.assert_array_equal(hist.remaining_dwell_series([0.0, 10.0]), [0.0, 0.0])
    np.testing.assert_array_equal(hist.mass_ahead_series([0.0, 10.0], [15000.0, 15200.0]),
                                  [15000.0, 15200.0])


def test_replayed_ecp_trace_gives_the_driven_dwell():
    # the real chain: synthetic sensors -> OnlineECP -> its recorded distance, speed, mass
    route = paper_like_route()
    hist = StopHistory(route)
    for seed in (1, 2):
        est = replay_trace(route, drive_trace(route, dwell_s=20.0, seed=seed))
        hist.add_trip(est.distance_m, est.speed_mps, est.time_s, est.mass_kg)
    tab = hist.table()
    assert tab.distance_m.size == 2
    np.testing.assert_allclose(tab.stop_probability, 1.0)
    # 1 s samples: the standstill is seen to +-1 s, and the last braking sample may be below
    # the standstill speed
    np.testing.assert_allclose(tab.dwell_s, 20.0, atol=2.0)
    # constant mass: the change is the ECAS noise (40 kg per reading) at most 3 sigma
    np.testing.assert_allclose(tab.mass_change_kg, 0.0, atol=170.0)


@st.composite
def histories(draw):
    n_stops = draw(st.integers(1, 5))
    pos = sorted(draw(st.lists(st.integers(6, 194), min_size=n_stops, max_size=n_stops,
                               unique=True).filter(lambda p: min(np.diff([0, *sorted(p), 200])) >= 6)))
    stops_m = [10.0 * p for p in pos]
    route = straight(stops_m)
    hist = StopHistory(route)
    for _ in range(draw(st.integers(1, 4))):
        calls = {s: (draw(st.integers(0, 60)), float(draw(st.integers(-1500, 1500))))
                 for s in stops_m}
        hist.add_trip(*trace(calls))
    return hist, stops_m


@settings(max_examples=40, deadline=None)
@given(histories(), st.lists(st.floats(0.0, LENGTH_M), min_size=2, max_size=40))
def test_remaining_dwell_is_monotone_and_zero_past_the_last_stop(hs, xs):
    hist, stops_m = hs
    x = np.sort(np.asarray(xs))
    dwell = hist.remaining_dwell_series(x)
    assert np.all(dwell >= 0.0)
    assert np.all(np.diff(dwell) <= 1e-9)
    last_zone = stops_m[-1] - BUS_STOP_ZONE_M[0]
    assert np.all(dwell[x >= last_zone] == 0.0)
    assert hist.remaining_dwell_s(0.0) == pytest.approx(
        float(np.sum(hist.table().stop_probability * hist.table().dwell_s)))
    np.testing.assert_allclose([hist.remaining_dwell_s(v) for v in x], dwell)


@settings(max_examples=40, deadline=None)
@given(histories(), st.floats(0.0, LENGTH_M - 1.0), st.floats(9000.0, 20000.0))
def test_mass_ahead_is_the_distance_weighted_mean_of_the_expected_load(hs, x, m_now):
    hist, _ = hs
    tab = hist.table()
    ahead = tab.distance_m > x + BUS_STOP_ZONE_M[0]  # the query's notion of "ahead"
    s = np.linspace(x, LENGTH_M, 200001)
    load = m_now + (tab.mass_change_kg[ahead][None, :]
                    * (s[:, None] >= tab.distance_m[ahead][None, :])).sum(axis=1)
    mean = float(np.sum(0.5 * (load[1:] + load[:-1]) * np.diff(s)) / (LENGTH_M - x))
    # the quadrature misplaces each step by at most one grid cell
    cell = (LENGTH_M - x) / 200000
    tol = 1e-9 + np.abs(tab.mass_change_kg).sum() * cell / (LENGTH_M - x)
    assert hist.mass_ahead_kg(x, m_now) == pytest.approx(mean, abs=tol)
    np.testing.assert_allclose(hist.mass_ahead_series([x], [m_now]), [hist.mass_ahead_kg(x, m_now)])


# ------------------------------------------------------------------ mass correction
@pytest.fixture(scope="module")
def paper_ecp():
    return ecp.OnlineECP(paper_like_route())


def test_mass_correction_matches_the_ecp_recomputed_at_the_new_mass(paper_ecp):
    e = paper_ecp
    worst = 0.0
    for m0 in (12000.0, 18000.0):
        for v in (0.0, 12.0):
            for i in range(0, e.route.n_points - 1, 40):
                e0 = e.remaining_energy_j(i, v, m0)
                for dm in (-1500.0, 1500.0):
                    true = e.remaining_energy_j(i, v, m0 + dm)
                    if true < 1e6:
                        continue
                    s = mass_sensitivity_j_per_kg(e, i, v, m0, m0 + dm)
                    got = mass_corrected_remaining_j(e0, m0, m0 + dm, s)
                    worst = max(worst, abs(got - true) / true)
                    assert abs(got - true) < 0.1 * abs(true - e0)  # the correction is most of it
    assert worst < 0.00085  # measured: at most 0.083 % of E_remaining for +-1.5 t


def test_mass_correction_for_loads_changing_at_the_stops_ahead(paper_ecp):
    e = paper_ecp
    route = e.route
    d0 = route.distance_m - route.distance_m[0]
    stops = [int(j) for j in route.stop_indices if 0 < j < route.n_points - 1]
    rng = np.random.default_rng(0)
    errs, plain = [], []
    for _ in range(40):
        m_now = rng.uniform(11000.0, 17000.0)
        dms = rng.uniform(-1500.0, 1500.0, len(stops))
        i, v = int(rng.integers(0, stops[0] - 10)), float(rng.choice([0.0, 8.0, 14.0]))
        masses = m_now + np.concatenate([[0.0], np.cumsum(dms)])
        # the remaining energy leg by leg at each leg's mass (the profile is 0 at stops)
        legs = [i, *stops]
        exact = 0.0
        for k, start in enumerate(legs):
            v0 = v if k == 0 else 0.0
            after = e.remaining_energy_j(legs[k + 1], 0.0, masses[k]) if k + 1 < len(legs) else 0.0
            exact += e.remaining_energy_j(start, v0, masses[k]) - after
        m_bar = m_now + sum(dm * (d0[-1] - d0[j]) for dm, j in zip(dms, stops)) / (d0[-1] - d0[i])
        e0 = e.remaining_energy_j(i, v, m_now)
        got = mass_corrected_remaining_j(e0, m_now, m_bar,
                                         mass_sensitivity_j_per_kg(e, i, v, m_now, m_bar))
        errs.append(abs(got - exact) / exact)
        plain.append(abs(e0 - exact) / exact)
    # measured on 200 draws: max 1.6 %, mean 0.24 %; uncorrected mean 2.9 %
    assert max(errs) < 0.017 and np.mean(errs) < 0.005
    assert np.mean(errs) < 0.25 * np.mean(plain)


# ------------------------------------------------------------------ battery energy
def test_battery_trip_energy_adds_the_auxiliaries_over_the_whole_trip():
    # 22 min winter trip, 10 kW HVAC: 8 min gone, 11 min driving, 1 min queues, 2 min dwell
    e = battery_trip_energy_j(20e6, 10e3, 480.0, 660.0, 60.0, 120.0)
    assert e == pytest.approx(20e6 + 10e3 * 1320.0)
    arr = battery_trip_energy_j(np.array([20e6, 19e6]), 10e3, [0.0, 10.0], [100.0, 90.0])
    np.testing.assert_allclose(arr, [20e6 + 1e6, 19e6 + 1e6])


# ------------------------------------------------------------------ bad input
def test_bad_input_raises_naming_the_input():
    route = straight()
    d, v, t, m = trace({700.0: (20, 0.0), 1400.0: (20, 0.0)})
    hist = StopHistory(route)
    with pytest.raises(ecp.InputError, match=r"speed_mps: length .* differs from distance_m"):
        hist.add_trip(d, v[:-1], t, m)
    bad = m.copy()
    bad[5] = np.nan
    with pytest.raises(ecp.InputError, match=r"mass_kg: non-finite value at sample 5"):
        hist.add_trip(d, v, t, bad)
    with pytest.raises(ecp.InputError, match=r"remaining_dwell_s.distance_m: must be finite"):
        hist.remaining_dwell_s(math.nan)
    with pytest.raises(ecp.InputError, match=r"mass_ahead_kg.mass_now_kg"):
        hist.mass_ahead_kg(0.0, math.nan)
    with pytest.raises(ecp.InputError, match=r"mass_ahead_series.mass_kg: length"):
        hist.mass_ahead_series([0.0, 1.0], [1.0])
    with pytest.raises(ecp.InputError, match=r"battery_trip_energy_j.remaining_dwell_s: .*NaN"):
        battery_trip_energy_j(1e6, 1e4, 0.0, 10.0, 0.0, math.nan)
    with pytest.raises(ecp.InputError, match=r"battery_trip_energy_j.elapsed_s: must be >= 0"):
        battery_trip_energy_j(1e6, 1e4, -1.0, 10.0)
    with pytest.raises(ecp.InputError, match=r"mass_corrected_remaining_j.sensitivity_j_per_kg"):
        mass_corrected_remaining_j(1e6, 15000.0, 15500.0, math.nan)
