"""The compiled on-line update (one bus) and FleetECP (many buses in one call) against the
Python reference update, bit for bit (issue 15, part 1: a batched fleet step)."""
import copy
import math

import numpy as np
import pytest

import ecp
from ecp import ECPFlag
from ecp.errors import InputError
from ecp.fleet import FleetECP
from ecp.synthetic import Slowdown, drive_trace, paper_like_route, graded_route

P = ecp.BusParams()
SIGNALS = ["lon_deg", "lat_deg", "speed_mps", "voltage_v", "current_a", "mass_ecas_kg",
           "standstill", "kneeling", "pedal_pressed"]


@pytest.fixture(scope="module")
def route():
    return paper_like_route()


def _python(o):
    """``o`` updated by the Python reference path only."""
    o._compiled_lonlat = o._compiled_xy = False
    return o


def _rows(route, n_buses, seed):
    """Signals of ``n_buses`` drives on one clock, each with the faults the update flags:
    GPS outliers and a run of fixes far ahead (a jump), missing fixes, U I not finite, an
    ECAS weight out of range, a speed out of range, and a repeated time; steps of uneven
    length."""
    rng = np.random.default_rng(seed)
    buses = []
    for b in range(n_buses):
        slow = [Slowdown(float(s), float(s) + 80.0, float(rng.uniform(2.0, 6.0)))
                for s in rng.uniform(300.0, 8000.0, 2)]
        tr = drive_trace(route, P, mass_kg=float(rng.uniform(13000, 18000)), slowdowns=slow,
                         dwell_s=20.0, seed=int(rng.integers(1 << 31)))
        still = tr["standstill"].to_numpy(bool)
        tr.loc[still, "mass_ecas_kg"] += rng.normal(0.0, 40.0, int(still.sum()))
        sig = tr[SIGNALS].to_numpy(object)
        sig[40 + b::97, 0] = sig[40 + b::97, 0] + 0.01          # outliers, off the route
        sig[300 + b:306 + b, 0] = sig[300 + b:306 + b, 0] + 0.004  # fixes far ahead: a jump
        sig[60 + b::211, 1] = math.nan                           # no fix
        sig[70 + b::131, 4] = math.inf                           # I not finite
        sig[90 + b::151, 5] = -1.0                               # ECAS out of range
        sig[95 + b::173, 2] = 99.0                               # speed out of range
        buses.append(sig)
    n = min(len(s) for s in buses)
    times = np.cumsum(rng.uniform(0.6, 1.4, n))  # uneven steps: dt is not a power of two
    times[200] = times[199]  # time did not advance
    return times, [s[:n] for s in buses]


def _assert_same(a, b):
    assert [np.float64(v).tobytes() for v in a] == [np.float64(v).tobytes() for v in b], (a, b)


@pytest.mark.parametrize("graded", [False, True])
def test_compiled_and_fleet_updates_are_the_python_update_bit_for_bit(route, graded):
    if graded:
        route = graded_route(route)
    times, buses = _rows(route, 6, seed=3)
    ref = [_python(ecp.OnlineECP(route, P)) for _ in buses]
    one = [ecp.OnlineECP(route, P) for _ in buses]
    many = [ecp.OnlineECP(route, P) for _ in buses]
    assert one[0]._compiled_lonlat and not ref[0]._compiled_lonlat
    fleet = FleetECP(capacity=2)  # grows twice while attaching
    slots = np.array([fleet.attach(o) for o in many])
    flags = 0
    for k, t in enumerate(times):
        want = [o.update(t, *s[k]) for o, s in zip(ref, buses)]
        got = [o.update(t, *s[k]) for o, s in zip(one, buses)]
        fleet.update(slots, t, *(np.array([s[k][j] for s in buses]) for j in range(9)))
        for w, g, o in zip(want, got, many):
            _assert_same(w, g)
            _assert_same(w, o.last)
            flags |= w.flag_bits
        np.testing.assert_array_equal(fleet.estimates(slots), np.array([tuple(o.last) for o in many]))
    # every condition of ECPFlag met at least once, so every branch was compared
    assert flags == sum(ECPFlag), ECPFlag(flags)


def test_a_predictor_carries_its_state_in_and_out_of_the_fleet(route):
    """Attached mid-trip, stepped by the fleet, detached: it then goes on as one that was
    never attached; the slot is reused by another bus; the state is the predictor's own again
    (the fleet's next steps do not touch it)."""
    times, (sig,) = _rows(route, 1, seed=7)
    alone, moved = ecp.OnlineECP(route, P), ecp.OnlineECP(route, P)
    fleet = FleetECP(capacity=1)
    for k, t in enumerate(times):
        if k == 150:
            slot = fleet.attach(moved)
        if k == 450:
            assert fleet.detach(slot) is moved
            other = ecp.OnlineECP(route, P)
            assert fleet.attach(other) == slot
        want = alone.update(t, *sig[k])
        if 150 <= k < 450:
            fleet.update(np.array([slot]), t, *(np.array([v]) for v in sig[k]))
            got = moved.last
        else:
            got = moved.update(t, *sig[k])
        _assert_same(want, got)
    before = moved.last
    fleet.update(np.array([slot]), times[-1] + 1.0, *(np.array([v]) for v in sig[-1]))
    assert moved.last == before and fleet.ecp(slot) is other


def test_copies_and_new_params_of_an_attached_predictor_are_independent(route):
    times, (sig,) = _rows(route, 1, seed=11)
    o, ref = ecp.OnlineECP(route, P), ecp.OnlineECP(route, P)
    fleet = FleetECP()
    slot = fleet.attach(o)
    for k in range(200):
        fleet.update(np.array([slot]), times[k], *(np.array([v]) for v in sig[k]))
        ref.update(times[k], *sig[k])
    twin = copy.deepcopy(o)
    assert twin.tracker._s is twin._st  # the copy's tracker reads its own state row
    heavier = o.with_params(P, mass_factor=1.1)
    heavier_ref = ref.with_params(P, mass_factor=1.1)
    for k in range(200, 400):
        fleet.update(np.array([slot]), times[k], *(np.array([v]) for v in sig[k]))
        for a, b in ((twin, ref), (heavier, heavier_ref)):
            _assert_same(b.update(times[k], *sig[k]), a.update(times[k], *sig[k]))
    _assert_same(o.last, twin.last)


def test_the_fleet_raises_as_the_update_would(route):
    fleet = FleetECP()
    o = ecp.OnlineECP(route, P)
    slot = fleet.attach(o)
    lon, lat = float(route.lon_deg[0]), float(route.lat_deg[0])
    with pytest.raises(InputError, match="no usable mass yet") as fleet_err:
        fleet.update(np.array([slot]), 0.0, [lon], [lat], [0.0], [650.0], [0.0], [math.nan],
                     [False], [False], [False])
    with pytest.raises(InputError) as own_err:
        ecp.OnlineECP(route, P).update(0.0, lon, lat, 0.0, 650.0, 0.0, math.nan, False)
    assert str(fleet_err.value) == str(own_err.value)
    with pytest.raises(InputError, match="already attached"):
        fleet.attach(o)
    with pytest.raises(InputError, match="one value per slot"):
        fleet.update(np.array([slot]), 1.0, [lon, lon], [lat], [0.0], [650.0], [0.0], [1.5e4],
                     [True], [False], [False])
    with pytest.raises(InputError, match="holds no predictor"):
        fleet.detach(slot + 1)
    with pytest.raises(InputError, match="capacity"):
        FleetECP(capacity=0)


def test_predictors_the_kernel_cannot_run_keep_the_python_update(route):
    """A loss that is not a LossMap is not attached (its caller updates it on its own); a
    route without geometry runs compiled and flags every fix as bad GPS, as the reference."""
    custom = ecp.BusParams(loss=lambda v, f: 0.05 * np.abs(np.asarray(f) * np.asarray(v)))
    o = ecp.OnlineECP(route, custom)
    assert not o._compiled_lonlat and not FleetECP.supports(o)
    with pytest.raises(InputError, match="needs its own update"):
        FleetECP().attach(o)
    bare = ecp.Route(route.distance_m, route.speed_limit_mps, route.curvature_per_m, route.is_stop)
    times, (sig,) = _rows(route, 1, seed=5)
    a, b = ecp.OnlineECP(bare, P), _python(ecp.OnlineECP(bare, P))
    assert a.tracker is None and FleetECP.supports(a)
    for k in range(120):
        got, want = a.update(times[k], *sig[k]), b.update(times[k], *sig[k])
        _assert_same(want, got)
        assert got.flag_bits & ECPFlag.BAD_GPS
