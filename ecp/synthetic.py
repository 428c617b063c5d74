"""A built-in route like the paper's and a simple driven trace on it, for demos, tests and
benchmarks. The co-simulation (SUMO) is the real source of traces; this is the small,
dependency-free one."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .energy import inverter_power_w, segment_kinematics, wheel_force_n
from .errors import InputError
from .geo import Projection
from .params import BusParams
from .route import Route
from .tables import prediction_tables

#: Where the paper-like route lies: a flat rural area (Helmond, NL, near the paper's lab).
ORIGIN_LON_DEG, ORIGIN_LAT_DEG = 5.6500, 51.4800


def paper_like_route(n_points: int = 1285, length_m: float = 8725.0) -> Route:
    """A closed 8.725 km route of 1,285 points, as in the paper's section III-B.

    A rounded rectangle driven clockwise with corners of 25-40 m radius, limits of 30, 50 and
    60 km/h in sections, the start/stop point and two intermediate stops. Its geometry is
    invented (the paper's route is only shown as a map); its statistics are the paper's.
    """
    if n_points < 50 or length_m < 1000:
        raise InputError("paper_like_route: needs n_points >= 50 and length_m >= 1000")
    side_x, side_y, radius = 2900.0, 1400.0, 30.0
    # rounded rectangle polyline, clockwise, starting mid-bottom
    pts = []
    corners = [(side_x, 0.0, -90.0), (side_x, side_y, 0.0), (0.0, side_y, 90.0), (0.0, 0.0, 180.0)]
    pts.append((side_x / 2, -radius))
    for cx, cy, start in corners:
        ox = cx + (-radius if cx > 0 else radius)
        oy = cy + (radius if cy == 0 else -radius)
        ang = np.radians(np.linspace(start, start + 90.0, 10))
        pts.extend(zip(ox + radius * np.cos(ang), oy + radius * np.sin(ang)))
    pts.append((side_x / 2 - 1.0, -radius))
    xy = np.asarray(pts)[::-1]  # clockwise
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    xy = xy * (length_m / s[-1])
    s *= length_m / s[-1]
    limits = np.select([s < 0.30 * length_m, s < 0.55 * length_m, s < 0.80 * length_m],
                       [50 / 3.6, 60 / 3.6, 30 / 3.6], 50 / 3.6)
    stops = [0.0, 0.33 * length_m, 0.67 * length_m]
    proj = Projection.utm_for(ORIGIN_LON_DEG, ORIGIN_LAT_DEG)
    x0, y0 = proj.to_xy(ORIGIN_LON_DEG, ORIGIN_LAT_DEG)
    # Each stop adds a point where it splits a leg, so search the spacing that gives n_points.
    lo, hi = length_m / (n_points + 5), length_m / (n_points - 5)
    for _ in range(60):
        spacing = 0.5 * (lo + hi)
        route = Route.from_polyline(xy[:, 0] + float(x0), xy[:, 1] + float(y0), limits, stops,
                                    spacing_m=spacing, projection=proj, name="paper-like")
        if route.n_points == n_points:
            break
        lo, hi = (spacing, hi) if route.n_points > n_points else (lo, spacing)
    return route


@dataclass(frozen=True)
class Slowdown:
    """An unexpected slowdown (traffic): speed capped at ``speed_mps`` between two distances."""

    start_m: float
    end_m: float
    speed_mps: float


def graded_route(route: Route, amplitude: float = 0.03, waves: float = 3.0) -> Route:
    """``route`` with a sinusoidal grade, ``amplitude`` [-] over ``waves`` hills along it
    (tests of the graded equations; geometry, limits and stops unchanged)."""
    s = route.distance_m / route.distance_m[-1]
    return Route(route.distance_m, route.speed_limit_mps, route.curvature_per_m, route.is_stop,
                 grade=amplitude * np.sin(2.0 * waves * np.pi * s), x_m=route.x_m, y_m=route.y_m,
                 lon_deg=route.lon_deg, lat_deg=route.lat_deg, projection=route.projection)


def driven_profile(route: Route, params: BusParams, slowdowns=()) -> np.ndarray:
    """Speeds [m/s] at the route points of a driver who follows the prediction's own rules
    (limits, corners, stops) and brakes for the given slowdowns."""
    vlim = route.speed_limit_mps.copy()
    d = route.distance_m - route.distance_m[0]
    for sd in slowdowns:
        vlim[(d >= sd.start_m) & (d <= sd.end_m)] = max(sd.speed_mps, 0.5)
    r = Route(route.distance_m, vlim, route.curvature_per_m, route.is_stop, name=route.name)
    return np.sqrt(prediction_tables(r, params).free_m2ps2)


def drive_trace(route: Route, true_params: BusParams = BusParams(), *, mass_kg: float = 15000.0,
                slowdowns=(), dwell_s: float = 7.0, dt_s: float = 1.0, ecas_bias: float = 0.019,
                seed: int = 0, voltage_v: float = 650.0) -> pd.DataFrame:
    """Sample a drive along the route as the bus's sensors would report it.

    The bus drives :func:`driven_profile` (constant acceleration between points), stands
    ``dwell_s`` at every stop (kneeled for the first half), and its HV power follows the
    longitudinal model with ``true_params``. ECAS reads the mass with a bias plus an error
    proportional to acceleration, and far off while kneeled; GPS has 2 m noise.

    Returns
    -------
    DataFrame with the trace columns of :func:`ecp.replay.replay_trace` plus the truth:
    ``distance_m`` and ``power_true_w``.
    """
    if not (dt_s > 0 and math.isfinite(dt_s)):
        raise InputError(f"drive_trace: dt_s must be > 0, got {dt_s}")
    rng = np.random.default_rng(seed)
    v = driven_profile(route, true_params, slowdowns)
    d = route.distance_m
    v_seg, acc, seg_t = segment_kinematics(d, v, true_params.accel_limit_mps2,
                                           true_params.decel_limit_mps2)
    grade = route.segment_grade()
    power = inverter_power_w(v_seg, wheel_force_n(acc, v_seg, mass_kg, true_params, grade),
                             true_params)
    # timeline: segments, with a dwell inserted before leaving every stop (not the last)
    dwell = np.where(route.is_stop[:-1], dwell_s, 0.0)
    seg_start = np.concatenate([[0.0], np.cumsum(seg_t + dwell)[:-1]]) + dwell
    t_end = float(seg_start[-1] + seg_t[-1])
    times = np.arange(0.0, t_end, dt_s)
    times = np.append(times, t_end)  # the arrival is always sampled
    k = np.clip(np.searchsorted(seg_start, times, side="right") - 1, 0, seg_t.size - 1)
    tau = times - seg_start[k]
    moving = tau >= 0
    tau_c = np.clip(tau, 0.0, seg_t[k])
    pos = d[k] + v[k] * tau_c + 0.5 * acc[k] * tau_c ** 2
    speed = np.where(moving, v[k] + acc[k] * tau_c, 0.0)
    speed = np.maximum(speed, 0.0)
    p_w = np.where(moving & (tau <= seg_t[k]), power[k], true_params.aux_power_w)
    standstill = speed < 0.1
    kneeling = ~moving & (tau < -0.5 * dwell[k])
    accel_now = np.where(moving & ~standstill, acc[k], 0.0)  # at rest: no load transfer
    ecas = mass_kg * (1 + ecas_bias) + 900.0 * accel_now + rng.normal(0, 40.0, times.size)
    ecas = np.where(kneeling, ecas - 0.25 * mass_kg, ecas)
    x = np.interp(pos, d, route.x_m) + rng.normal(0, 2.0, times.size)
    y = np.interp(pos, d, route.y_m) + rng.normal(0, 2.0, times.size)
    lon, lat = route.projection.to_lonlat(x, y)
    u = voltage_v - 0.05 * p_w / voltage_v  # 50 mOhm pack, enough for a plausible sag
    return pd.DataFrame({
        "time_s": times, "lon_deg": lon, "lat_deg": lat, "speed_mps": speed,
        "voltage_v": u, "current_a": p_w / u, "mass_ecas_kg": ecas,
        "standstill": standstill, "kneeling": kneeling, "pedal_pressed": p_w > 1000.0,
        "distance_m": pos - d[0], "power_true_w": p_w,
    })
