"""A straightforward per-point implementation of eqs. (2)-(13), as the paper states them.

It exists as the baseline that the vectorised code is checked against (tests) and timed
against (benchmarks/ecp_update.py). Not for production use: it is a Python loop over points.
"""
from __future__ import annotations

import math

from .params import GRAVITY_MPS2, BusParams
from .route import Route


def remaining_energy_loop_j(route: Route, index: int, speed_mps: float, mass_kg: float,
                            params: BusParams = BusParams()) -> tuple[float, list[float]]:
    """E_remaining by explicit loops; returns (energy [J], predicted speeds at index..N-1)."""
    d = [float(x) for x in route.distance_m]
    n = len(d)
    vmax = []
    for i in range(n):
        c = abs(float(route.curvature_per_m[i]))
        v_curv = math.sqrt(params.lateral_accel_limit_mps2 / c) if c > 0 else math.inf
        v_stop = 0.0 if route.is_stop[i] else math.inf
        vmax.append(min(float(route.speed_limit_mps[i]), v_curv, v_stop))          # (2)-(4)
    v = [0.0] * n
    v[index] = speed_mps                                                              # (6)
    for i in range(index, n - 1):                                                     # (5)
        v[i + 1] = min(math.sqrt(v[i] ** 2 + 2 * params.accel_limit_mps2 * (d[i + 1] - d[i])),
                       vmax[i + 1])
    if index < n - 1:
        v[n - 1] = 0.0                                                                # v_N = 0
    for i in range(n - 1, index + 1, -1):                                             # (7)
        v[i - 1] = min(math.sqrt(v[i] ** 2 - 2 * params.decel_limit_mps2 * (d[i] - d[i - 1])),
                       v[i - 1])
    grade = route.grade
    energy = 0.0
    for i in range(index, n - 1):
        dd = d[i + 1] - d[i]
        tri = math.sqrt(2 * dd * (1 / params.accel_limit_mps2 - 1 / params.decel_limit_mps2))
        vsum = v[i] + v[i + 1]
        dt = 2 * dd / vsum if vsum > 0 else math.inf                                 # (8)
        dt = min(dt, tri)  # a crawl is driven as the accel-decel triangle (energy.py)
        vs = dd / dt                                                                  # (9)
        a = (v[i + 1] - v[i]) / dt                                                    # (10)
        if grade is None:
            resist = params.rolling_coef * mass_kg * GRAVITY_MPS2
        else:
            g = 0.5 * (float(grade[i]) + float(grade[i + 1]))
            resist = mass_kg * GRAVITY_MPS2 * (params.rolling_coef + g) / math.sqrt(1 + g * g)
        f = params.effective_mass_factor * mass_kg * a + resist + params.aero_coef_kg_per_m * vs ** 2  # (11)
        loss = params.loss.scalar(vs, f) if hasattr(params.loss, "scalar") else float(params.loss(vs, f))
        p = f * vs + loss + params.aux_power_w                                       # (12)
        energy += p * dt                                                              # (13)
    return energy, v[index:]
