"""The route: the paper's discretised route points i = 1..N (section II-A)."""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .errors import InputError
from .geo import LocalFit, Projection

#: Columns of the route CSV format: name -> (required, meaning and unit).
CSV_COLUMNS = {
    "distance_m": (True, "cumulative distance from the first point [m], strictly increasing"),
    "speed_limit_mps": (True, "legislated speed limit at the point [m/s], > 0"),
    "curvature_per_m": (True, "road curvature [1/m], signed (left turns positive)"),
    "is_stop": (True, "1 where the bus stops (bus stop or terminal), else 0; last row 1"),
    "lon_deg": (False, "GPS longitude [deg]"),
    "lat_deg": (False, "GPS latitude [deg]"),
    "x_m": (False, "projected x [m]"),
    "y_m": (False, "projected y [m]"),
    "grade": (False, "road grade rise/run [-] at the point"),
}

#: Width (standard deviation) of the kernel that turns vertex turns into curvature [m].
CURVATURE_SIGMA_M = 8.0
#: Window over which the grade is estimated from elevations [m]: map heights carry single-node
#: spikes (Monaco's OSM: one node 12 m above its neighbours over 30 m) that a shorter window
#: turns into impossible slopes.
GRADE_WINDOW_M = 50.0


def _array(name: str, values, n: Optional[int], dtype=float) -> np.ndarray:
    try:
        arr = np.array(values, dtype=dtype)
    except (TypeError, ValueError):
        raise InputError(f"Route.{name}: not a numeric array") from None
    if arr.ndim != 1:
        raise InputError(f"Route.{name}: must be 1-D, got shape {arr.shape}")
    if n is not None and arr.size != n:
        raise InputError(f"Route.{name}: length {arr.size} differs from distance_m's {n}")
    if dtype is float and not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise InputError(f"Route.{name}: non-finite value at point {bad}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Route:
    """A bus route as N points with the information the prediction needs.

    Parameters
    ----------
    distance_m : (N,) cumulative distance [m], strictly increasing.
    speed_limit_mps : (N,) legislated speed limit [m/s], > 0.
    curvature_per_m : (N,) road curvature [1/m].
    is_stop : (N,) bool, the bus stops here; the last point must be a stop.
    lon_deg, lat_deg : optional (N,) GPS coordinates [deg]; needed to match GPS fixes.
    grade : optional (N,) road grade [-] (rise/run); None for a flat route as in the paper.
    x_m, y_m : optional (N,) projected coordinates [m]; computed from lon/lat when omitted.
    projection : the projection between lon/lat and x/y; the local UTM zone when omitted.
    name : a label for messages and reports.
    """

    distance_m: np.ndarray
    speed_limit_mps: np.ndarray
    curvature_per_m: np.ndarray
    is_stop: np.ndarray
    lon_deg: Optional[np.ndarray] = None
    lat_deg: Optional[np.ndarray] = None
    grade: Optional[np.ndarray] = None
    x_m: Optional[np.ndarray] = None
    y_m: Optional[np.ndarray] = None
    projection: Optional[Projection] = None
    name: str = "route"
    _gps_fit: Optional[LocalFit] = field(init=False, repr=False, default=None)

    def __post_init__(self) -> None:
        d = _array("distance_m", self.distance_m, None)
        n = d.size
        if n < 2:
            raise InputError(f"Route.distance_m: needs at least 2 points, got {n}")
        if np.any(np.diff(d) <= 0):
            bad = int(np.flatnonzero(np.diff(d) <= 0)[0]) + 1
            raise InputError(f"Route.distance_m: not strictly increasing at point {bad}")
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        set_("distance_m", d)
        vlim = _array("speed_limit_mps", self.speed_limit_mps, n)
        if np.any(vlim <= 0):
            raise InputError(f"Route.speed_limit_mps: must be > 0, point {int(np.argmin(vlim))} "
                             f"has {float(vlim.min())}")
        set_("speed_limit_mps", vlim)
        set_("curvature_per_m", _array("curvature_per_m", self.curvature_per_m, n))
        stop_raw = _array("is_stop", self.is_stop, n)
        if not np.all((stop_raw == 0) | (stop_raw == 1)):
            raise InputError("Route.is_stop: values must be booleans (0/1)")
        stop = stop_raw.astype(bool)
        stop.setflags(write=False)
        if not stop[-1]:
            raise InputError("Route.is_stop: the last point must be a stop (the trip ends there)")
        set_("is_stop", stop)
        if self.grade is not None:
            g = _array("grade", self.grade, n)
            if np.any(np.abs(g) > 0.35):
                raise InputError(f"Route.grade: |grade| > 0.35 at point {int(np.argmax(np.abs(g)))}"
                                 " (is it in percent instead of rise/run?)")
            set_("grade", g)
        for a, b in (("lon_deg", "lat_deg"), ("x_m", "y_m")):
            if (getattr(self, a) is None) != (getattr(self, b) is None):
                raise InputError(f"Route.{a}/{b}: give both or neither")
        if self.lon_deg is not None:
            lon = _array("lon_deg", self.lon_deg, n)
            lat = _array("lat_deg", self.lat_deg, n)
            if np.any(np.abs(lon) > 180) or np.any(np.abs(lat) > 90):
                raise InputError("Route.lon_deg/lat_deg: out of range (lon within +-180, lat +-90)")
            set_("lon_deg", lon)
            set_("lat_deg", lat)
            if self.projection is None:
                set_("projection", Projection.utm_for(lon, lat))
            if self.x_m is None:
                x, y = self.projection.to_xy(lon, lat)
                set_("x_m", x)
                set_("y_m", y)
            margin = 0.02  # deg, about 1.5-2 km: room for GPS noise and detours
            set_("_gps_fit", LocalFit(self.projection,
                                      (float(lon.min()) - margin, float(lon.max()) + margin),
                                      (float(lat.min()) - margin, float(lat.max()) + margin)))
        if self.x_m is not None:
            set_("x_m", _array("x_m", self.x_m, n))
            set_("y_m", _array("y_m", self.y_m, n))

    # ----------------------------------------------------------------- properties
    @property
    def n_points(self) -> int:
        return int(self.distance_m.size)

    @property
    def length_m(self) -> float:
        return float(self.distance_m[-1] - self.distance_m[0])

    @property
    def stop_indices(self) -> np.ndarray:
        return np.flatnonzero(self.is_stop)

    @property
    def has_geometry(self) -> bool:
        return self.x_m is not None

    def gps_to_xy(self, lon_deg: float, lat_deg: float) -> tuple[float, float]:
        """Project one GPS fix into the route's x/y [m] (fast local fit of the projection)."""
        if self._gps_fit is None:
            raise InputError(f"Route {self.name!r}: has no lon/lat, so GPS fixes cannot be matched")
        return self._gps_fit.to_xy(lon_deg, lat_deg)

    def segment_grade(self) -> Optional[np.ndarray]:
        """Grade of each segment [-]: the mean of its two end points, or None when flat."""
        if self.grade is None:
            return None
        return 0.5 * (self.grade[:-1] + self.grade[1:])

    # ----------------------------------------------------------------- builders
    @classmethod
    def from_polyline(cls, x_m, y_m, speed_limit_mps, stop_distance_m, *, spacing_m: float = 6.8,
                      z_m=None, to_lonlat: Optional[Callable] = None,
                      projection: Optional[Projection] = None,
                      curvature_sigma_m: float = CURVATURE_SIGMA_M,
                      name: str = "route") -> "Route":
        """Build a route from a driven polyline, resampled to about ``spacing_m``.

        Parameters
        ----------
        x_m, y_m : (M,) polyline vertices in projected coordinates [m].
        speed_limit_mps : (M,) limit of the polyline segment that starts at each vertex [m/s].
        stop_distance_m : distances along the polyline of the stops [m]; the end is always a
            stop. Each stop becomes a route point exactly.
        spacing_m : target spacing of the route points [m] (the paper: 6.8 m).
        z_m : optional (M,) elevation [m]; the grade is derived from it.
        to_lonlat : optional vectorised (x_m, y_m) -> (lon_deg, lat_deg); or give projection.
        curvature_sigma_m : width of the curvature kernel, see :func:`curvature_from_polyline` [m].
        """
        x = np.asarray(x_m, float)
        y = np.asarray(y_m, float)
        vlim = np.asarray(speed_limit_mps, float)
        if not (x.shape == y.shape == vlim.shape) or x.ndim != 1:
            raise InputError("Route.from_polyline: x_m, y_m and speed_limit_mps must be 1-D of "
                             "equal length")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise InputError("Route.from_polyline: x_m/y_m contain NaN or infinite values")
        seg = np.hypot(np.diff(x), np.diff(y))
        keep = np.concatenate([[True], seg > 1e-6])  # drop repeated vertices
        x, y, vlim = x[keep], y[keep], vlim[keep]
        z = None if z_m is None else np.asarray(z_m, float)[keep]
        s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        if x.size < 2:
            raise InputError("Route.from_polyline: needs at least two distinct vertices")
        if spacing_m <= 0 or not math.isfinite(spacing_m):
            raise InputError(f"Route.from_polyline: spacing_m must be > 0, got {spacing_m}")
        stops = np.asarray(stop_distance_m, float).ravel()
        if np.any(~np.isfinite(stops)) or np.any(stops < -1e-6) or np.any(stops > s[-1] + 1e-6):
            raise InputError(f"Route.from_polyline: stop_distance_m must lie within 0..{s[-1]:.1f} m")
        breaks = np.unique(np.concatenate([[0.0, s[-1]], np.clip(stops, 0.0, s[-1])]))
        breaks = breaks[np.concatenate([[True], np.diff(breaks) > 1e-3])]
        breaks[-1] = s[-1]
        pieces = [np.linspace(a, b, max(1, int(math.ceil((b - a) / spacing_m))) + 1)[:-1]
                  for a, b in zip(breaks[:-1], breaks[1:])]
        d = np.concatenate(pieces + [[s[-1]]])
        xi = np.interp(d, s, x)
        yi = np.interp(d, s, y)
        seg_idx = np.clip(np.searchsorted(s, d, side="right") - 1, 0, s.size - 2)
        v_i = vlim[seg_idx]
        is_stop = np.zeros(d.size, bool)
        # Every stop is a break point of d (breaks closer than 1 mm were merged).
        stop_idx = np.searchsorted(d, np.clip(stops, 0.0, s[-1]) - 2e-3)
        is_stop[np.minimum(stop_idx, d.size - 1)] = True
        is_stop[-1] = True
        curv = curvature_from_polyline(x, y, d, curvature_sigma_m)
        grade = None
        if z is not None:
            grade = grade_from_elevation(s, z, d)
        lon = lat = None
        if to_lonlat is not None:
            lon, lat = to_lonlat(xi, yi)
        elif projection is not None:
            lon, lat = projection.to_lonlat(xi, yi)
        return cls(d, v_i, curv, is_stop, lon_deg=lon, lat_deg=lat, grade=grade, x_m=xi, y_m=yi,
                   projection=projection, name=name)

    def resample(self, spacing_m: float) -> "Route":
        """The same route with points about ``spacing_m`` apart, stops kept as exact points.

        Speed limits are held piecewise (the limit at a point holds until the next point),
        grade is interpolated linearly, curvature is re-estimated from x/y where the route has
        geometry and interpolated otherwise.
        """
        if spacing_m <= 0 or not math.isfinite(spacing_m):
            raise InputError(f"Route.resample: spacing_m must be > 0, got {spacing_m}")
        s = self.distance_m - self.distance_m[0]
        stop_d = s[self.is_stop]
        breaks = np.unique(np.concatenate([[0.0, s[-1]], stop_d]))
        pieces = [np.linspace(a, b, max(1, int(math.ceil((b - a) / spacing_m))) + 1)[:-1]
                  for a, b in zip(breaks[:-1], breaks[1:])]
        d = np.concatenate(pieces + [[s[-1]]])
        idx = np.clip(np.searchsorted(s, d, side="right") - 1, 0, s.size - 1)
        grade = None if self.grade is None else np.interp(d, s, self.grade)
        x = y = lon = lat = None
        if self.has_geometry:
            x, y = np.interp(d, s, self.x_m), np.interp(d, s, self.y_m)
            chord = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(self.x_m), np.diff(self.y_m)))])
            curv = curvature_from_polyline(self.x_m, self.y_m, np.interp(d, s, chord))
            if self.lon_deg is not None:
                lon, lat = self.projection.to_lonlat(x, y)
        else:
            curv = np.interp(d, s, self.curvature_per_m)
        return Route(d + self.distance_m[0], self.speed_limit_mps[idx], curv, np.isin(d, stop_d),
                     lon_deg=lon, lat_deg=lat, grade=grade, x_m=x, y_m=y,
                     projection=self.projection, name=self.name)

    @classmethod
    def from_csv(cls, path, *, name: Optional[str] = None) -> "Route":
        """Read a route CSV (columns: :data:`CSV_COLUMNS`)."""
        p = Path(path)
        if not p.is_file():
            raise InputError(f"{p}: route file not found")
        with p.open(newline="") as fh:
            reader = csv.DictReader(fh)
            header = reader.fieldnames or []
            unknown = [c for c in header if c not in CSV_COLUMNS]
            if unknown:
                raise InputError(f"{p}: unknown column {unknown[0]!r} (known: {', '.join(CSV_COLUMNS)})")
            missing = [c for c, (req, _) in CSV_COLUMNS.items() if req and c not in header]
            if missing:
                raise InputError(f"{p}: missing required column {missing[0]!r}")
            rows = list(reader)
        cols = {}
        for c in header:
            try:
                cols[c] = np.array([float(r[c]) for r in rows])
            except (TypeError, ValueError):
                bad = next(i for i, r in enumerate(rows) if not _is_float(r[c]))
                raise InputError(f"{p}: column {c!r} row {bad + 2} is not a number: {rows[bad][c]!r}") from None
        try:
            return cls(cols["distance_m"], cols["speed_limit_mps"], cols["curvature_per_m"],
                       cols["is_stop"], lon_deg=cols.get("lon_deg"), lat_deg=cols.get("lat_deg"),
                       grade=cols.get("grade"), x_m=cols.get("x_m"), y_m=cols.get("y_m"),
                       name=name or p.stem)
        except InputError as exc:
            raise InputError(f"{p}: {exc}") from None

    def to_csv(self, path) -> None:
        """Write the route in the CSV format read by :meth:`from_csv`."""
        cols = {"distance_m": self.distance_m, "speed_limit_mps": self.speed_limit_mps,
                "curvature_per_m": self.curvature_per_m, "is_stop": self.is_stop.astype(int)}
        for k in ("lon_deg", "lat_deg", "x_m", "y_m", "grade"):
            if getattr(self, k) is not None:
                cols[k] = getattr(self, k)
        with Path(path).open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for row in zip(*cols.values()):
                w.writerow([repr(float(v)) if not isinstance(v, (np.integer, int)) else int(v)
                            for v in row])


def _is_float(text) -> bool:
    try:
        float(text)
        return True
    except (TypeError, ValueError):
        return False


def curvature_from_polyline(x_m, y_m, at_distance_m, sigma_m: float = CURVATURE_SIGMA_M):
    r"""Signed curvature [1/m] of a polyline at given distances along it.

    Notes
    -----
    A polyline turns only at its vertices: by :math:`\Delta\theta_v` at arc length
    :math:`s_v`. Its curvature is that sum of point turns smoothed with a Gaussian kernel
    :math:`G_\sigma`,

    .. math:: c(s) = \sum_v \Delta\theta_v \, G_\sigma(s - s_v),

    which preserves the total turn of every bend. A dense shape of a circle gives its true
    curvature; a corner that a sparse shape draws as a single 90 degree vertex reads, with
    sigma = 8 m, as a peak of radius 12.8 m (the turning radius of a 12 m bus at a street
    corner) instead of an infinite curvature; and the jitter of a noisy shape, whose turns
    alternate in sign, averages out.
    """
    x = np.asarray(x_m, float)
    y = np.asarray(y_m, float)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    heading = np.unwrap(np.arctan2(np.diff(y), np.diff(x)))
    turn = np.diff(heading)  # at the interior vertices 1..M-2
    s_v = s[1:-1]
    at = np.asarray(at_distance_m, float)
    out = np.zeros(at.size)
    norm = 1.0 / (math.sqrt(2.0 * math.pi) * sigma_m)
    for lo in range(0, at.size, 2048):  # blocks bound the (points x vertices) matrix
        block = at[lo:lo + 2048]
        z = (block[:, None] - s_v[None, :]) / sigma_m
        out[lo:lo + 2048] = norm * (np.exp(-0.5 * z * z) @ turn)
    return out


def grade_from_elevation(s_m, z_m, at_distance_m, window_m: float = GRADE_WINDOW_M):
    """Road grade [-] at given distances: elevation difference across a window, over its length."""
    s = np.asarray(s_m, float)
    z = np.asarray(z_m, float)
    at = np.asarray(at_distance_m, float)
    lo = np.clip(at - 0.5 * window_m, 0.0, s[-1])
    hi = np.clip(at + 0.5 * window_m, 0.0, s[-1])
    span = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        g = (np.interp(hi, s, z) - np.interp(lo, s, z)) / span
    return np.clip(np.where(span > 1e-6, g, 0.0), -0.35, 0.35)
