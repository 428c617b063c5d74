"""The fast full-profile path and its batched forms against the per-point loop (1e-9)."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ecp
from ecp.energy import segment_energy_numpy_j
from ecp.reference import remaining_energy_loop_j
from ecp.velocity import profile_numpy

from .strategies import routes

P = ecp.BusParams()


@st.composite
def route_with_states(draw, max_states=12):
    route = draw(routes(with_grade=draw(st.booleans())))
    k = draw(st.integers(1, max_states))
    index = draw(st.lists(st.integers(0, route.n_points - 1), min_size=k, max_size=k))
    speed = draw(st.lists(st.floats(0.0, 25.0), min_size=k, max_size=k))
    mass = draw(st.lists(st.sampled_from([9000.0, 12500.0, 18000.0]) | st.floats(9000.0, 20000.0),
                         min_size=k, max_size=k))
    return route, np.array(index), np.array(speed), np.array(mass)


@settings(max_examples=150, deadline=None)
@given(route_with_states())
def test_compiled_profile_and_energy_are_bit_equal_to_numpy(case):
    route, index, speed, mass = case
    for i, v, m in zip(index, speed, mass):
        prof = ecp.predict_velocity(route, int(i), float(v), P)
        ref_v, ref_t = profile_numpy(route, int(i), float(v), P)
        assert np.array_equal(prof.speed_mps, ref_v) and np.array_equal(prof.time_s, ref_t)
        got = ecp.segment_energy_j(prof.distance_m, prof.speed_mps, float(m), P, prof.segment_grade)
        ref = segment_energy_numpy_j(prof.distance_m, prof.speed_mps, float(m), P, prof.segment_grade)
        assert np.array_equal(got, ref)


@settings(max_examples=150, deadline=None)
@given(route_with_states())
def test_batch_equals_the_loop(case):
    route, index, speed, mass = case
    got = ecp.remaining_energy_batch_j(route, index, speed, mass, P)
    ref = np.array([remaining_energy_loop_j(route, int(i), float(v), float(m), P)[0]
                    for i, v, m in zip(index, speed, mass)])
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-6)
    single = [ecp.remaining_energy_j(ecp.predict_velocity(route, int(i), float(v), P), float(m), P)
              for i, v, m in zip(index, speed, mass)]
    np.testing.assert_allclose(single, ref, rtol=1e-9, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(route_with_states(max_states=4))
def test_batch_with_any_loss_callable_equals_the_loop(case):
    route, index, speed, mass = case
    p_fn = ecp.BusParams(loss=ecp.drive_line_loss_w)
    got = ecp.remaining_energy_batch_j(route, index, speed, mass, p_fn)
    ref = [remaining_energy_loop_j(route, int(i), float(v), float(m), p_fn)[0]
           for i, v, m in zip(index, speed, mass)]
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-6)


@settings(max_examples=100, deadline=None)
@given(routes(with_grade=True), st.integers(0, 10_000), st.floats(0.0, 20.0), st.floats(9000.0, 20000.0))
def test_along_is_the_suffix_of_the_fixed_profile(route, at, speed, mass):
    index = at % route.n_points
    prof = ecp.predict_velocity(route, index, speed, P)
    along = ecp.remaining_energy_along_j(prof, mass, P)
    assert along.shape == prof.distance_m.shape and along[-1] == 0.0
    assert along[0] == pytest.approx(ecp.remaining_energy_j(prof, mass, P), rel=1e-9, abs=1e-6)
    for k in range(0, prof.distance_m.size, max(1, prof.distance_m.size // 7)):
        g = None if prof.segment_grade is None else prof.segment_grade[k:]
        tail = ecp.VelocityProfile(prof.distance_m[k:], prof.speed_mps[k:], prof.time_s[k:], g, index + k)
        assert along[k] == pytest.approx(ecp.remaining_energy_j(tail, mass, P), rel=1e-9, abs=1e-6)


def test_scalars_broadcast_against_arrays():
    route = ecp.Route([0.0, 10.0, 20.0, 30.0], [10.0] * 4, [0.0] * 4, [True, False, False, True])
    got = ecp.remaining_energy_batch_j(route, [0, 1, 3], 2.0, 15000.0)
    assert got.shape == (3,) and got[2] == 0.0
    assert got[0] == pytest.approx(remaining_energy_loop_j(route, 0, 2.0, 15000.0, P)[0], rel=1e-9)


@pytest.mark.parametrize("kw, message", [
    (dict(index=[0, 4]), r"^remaining_energy_batch_j: index 4 outside the route's 0\.\.3$"),
    (dict(index=[0.5]), "index must be integers"),
    (dict(speed_mps=[1.0, float("nan")]), r"speed_mps must be finite and in \[0, 60\] m/s, got nan"),
    (dict(mass_kg=[-1.0]), r"mass_kg must be finite and in \(0, 100000\] kg"),
    (dict(index=[0, 1, 2], speed_mps=[1.0, 2.0]), "must broadcast to one shape"),
])
def test_bad_batch_inputs_name_the_problem(kw, message):
    route = ecp.Route([0.0, 10.0, 20.0, 30.0], [10.0] * 4, [0.0] * 4, [True, False, False, True])
    args = dict(index=[0, 1], speed_mps=1.0, mass_kg=15000.0) | kw
    with pytest.raises(ecp.InputError, match=message):
        ecp.remaining_energy_batch_j(route, args["index"], args["speed_mps"], args["mass_kg"])


def test_segment_grade_of_the_wrong_length_is_refused():
    d = np.array([0.0, 10.0, 20.0])
    with pytest.raises(ecp.InputError, match="segment_grade must have 2 values"):
        ecp.segment_energy_j(d, np.array([1.0, 2.0, 0.0]), 15000.0, P, np.zeros(3))
