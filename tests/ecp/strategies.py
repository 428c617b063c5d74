"""Hypothesis strategies for random routes."""
import numpy as np
from hypothesis import strategies as st

import ecp


@st.composite
def routes(draw, min_points=3, max_points=120, with_grade=False):
    n = draw(st.integers(min_points, max_points))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    step = rng.uniform(0.5, 40.0, n - 1)
    d = np.concatenate([[0.0], np.cumsum(step)])
    vlim = rng.choice([30, 40, 50, 60, 70], n) / 3.6
    curv = np.where(rng.random(n) < 0.15, rng.uniform(-0.1, 0.1, n), 0.0)
    stop = rng.random(n) < 0.08
    stop[-1] = True
    grade = rng.uniform(-0.08, 0.08, n) if with_grade else None
    return ecp.Route(d, vlim, curv, stop, grade=grade)


@st.composite
def route_states(draw, with_grade=False):
    route = draw(routes(with_grade=with_grade))
    index = draw(st.integers(0, route.n_points - 1))
    speed = draw(st.floats(0.0, 25.0, allow_nan=False))
    return route, index, speed
