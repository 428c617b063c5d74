"""Map projections: GPS lon/lat to the projected x/y [m] in which routes are matched.

pyproj defines every projection. Converting one GPS fix per bus and step through pyproj costs
more than the whole prediction, so :class:`LocalFit` replaces it on a route's extent by a
bivariate cubic fitted to pyproj, and refuses to exist unless it reproduces pyproj to within
1 cm there.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from pyproj import CRS, Transformer

from .errors import InputError

WGS84 = "EPSG:4326"


@lru_cache(maxsize=64)
def _transformer(src: str, dst: str) -> Transformer:
    return Transformer.from_crs(CRS.from_user_input(src), CRS.from_user_input(dst), always_xy=True)


@dataclass(frozen=True)
class Projection:
    """A projected CRS plus an offset, as SUMO networks store it.

    Parameters
    ----------
    crs : anything ``pyproj.CRS.from_user_input`` accepts (EPSG code, PROJ string).
    offset_x_m, offset_y_m : added to the projected coordinates (SUMO's ``netOffset``).
    """

    crs: str
    offset_x_m: float = 0.0
    offset_y_m: float = 0.0

    def __post_init__(self) -> None:
        try:
            CRS.from_user_input(self.crs)
        except Exception as exc:  # pyproj raises its own CRSError with a long text
            raise InputError(f"Projection.crs: {self.crs!r} is not a valid CRS ({exc})") from None
        for name in ("offset_x_m", "offset_y_m"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"Projection.{name}: must be finite")

    @classmethod
    def utm_for(cls, lon_deg, lat_deg) -> "Projection":
        """The UTM zone (WGS 84) that contains the mean of the given points."""
        lon = float(np.mean(lon_deg))
        lat = float(np.mean(lat_deg))
        zone = int((lon + 180.0) // 6.0) % 60 + 1
        epsg = (32600 if lat >= 0 else 32700) + zone
        return cls(f"EPSG:{epsg}")

    @classmethod
    def from_sumo(cls, proj_parameter: str, net_offset: tuple[float, float]) -> "Projection":
        """From a SUMO net's ``<location projParameter=... netOffset=...>``."""
        return cls(proj_parameter, float(net_offset[0]), float(net_offset[1]))

    def to_xy(self, lon_deg, lat_deg) -> tuple[np.ndarray, np.ndarray]:
        """Projected x, y [m] of lon/lat [deg] (vectorised, pyproj)."""
        x, y = _transformer(WGS84, self.crs).transform(np.asarray(lon_deg, float),
                                                       np.asarray(lat_deg, float))
        return np.asarray(x) + self.offset_x_m, np.asarray(y) + self.offset_y_m

    def to_lonlat(self, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
        """Lon/lat [deg] of projected x, y [m] (vectorised, pyproj)."""
        lon, lat = _transformer(self.crs, WGS84).transform(
            np.asarray(x_m, float) - self.offset_x_m, np.asarray(y_m, float) - self.offset_y_m)
        return np.asarray(lon), np.asarray(lat)


@dataclass(frozen=True, eq=False)
class LocalFit:
    """A cubic stand-in for ``projection.to_xy`` on a bounding box, checked against pyproj.

    Parameters
    ----------
    projection : the projection it stands in for.
    lon_range_deg, lat_range_deg : the box (the route's extent plus a margin).
    max_error_m : the fit is rejected (InputError) if it misses pyproj by more than this on a
        dense check grid of the box.
    """

    projection: Projection
    lon_range_deg: tuple[float, float]
    lat_range_deg: tuple[float, float]
    max_error_m: float = 0.01
    _coef: tuple = field(init=False, repr=False)
    fit_error_m: float = field(init=False)

    def __post_init__(self) -> None:
        (lo0, lo1), (la0, la1) = self.lon_range_deg, self.lat_range_deg
        if not (lo1 > lo0 and la1 > la0):
            raise InputError("LocalFit: empty bounding box")
        c_lon, c_lat = 0.5 * (lo0 + lo1), 0.5 * (la0 + la1)
        h_lon, h_lat = 0.5 * (lo1 - lo0), 0.5 * (la1 - la0)
        g = np.linspace(-1.0, 1.0, 15)
        u, w = (a.ravel() for a in np.meshgrid(g, g))
        x, y = self.projection.to_xy(c_lon + h_lon * u, c_lat + h_lat * w)
        design = _cubic_terms(u, w)
        cx = np.linalg.lstsq(design, x, rcond=None)[0]
        cy = np.linalg.lstsq(design, y, rcond=None)[0]
        gc = np.linspace(-1.0, 1.0, 41)
        uc, wc = (a.ravel() for a in np.meshgrid(gc, gc))
        xc, yc = self.projection.to_xy(c_lon + h_lon * uc, c_lat + h_lat * wc)
        dc = _cubic_terms(uc, wc)
        err = float(np.max(np.hypot(dc @ cx - xc, dc @ cy - yc)))
        if err > self.max_error_m:
            raise InputError(f"LocalFit: cubic misses the projection by {err:.3f} m on the box "
                             f"(limit {self.max_error_m} m); the box is too large")
        object.__setattr__(self, "_coef", (c_lon, c_lat, 1.0 / h_lon, 1.0 / h_lat,
                                           tuple(map(float, cx)), tuple(map(float, cy))))
        object.__setattr__(self, "fit_error_m", err)

    def to_xy(self, lon_deg: float, lat_deg: float) -> tuple[float, float]:
        """Projected x, y [m] of one fix, in plain floats (a few hundred nanoseconds)."""
        c_lon, c_lat, s_lon, s_lat, cx, cy = self._coef
        u = (lon_deg - c_lon) * s_lon
        w = (lat_deg - c_lat) * s_lat
        uu, ww, uw = u * u, w * w, u * w
        uuu, uuw, uww, www = uu * u, uu * w, u * ww, ww * w
        x = (cx[0] + cx[1] * u + cx[2] * w + cx[3] * uu + cx[4] * uw + cx[5] * ww
             + cx[6] * uuu + cx[7] * uuw + cx[8] * uww + cx[9] * www)
        y = (cy[0] + cy[1] * u + cy[2] * w + cy[3] * uu + cy[4] * uw + cy[5] * ww
             + cy[6] * uuu + cy[7] * uuw + cy[8] * uww + cy[9] * www)
        return x, y


def _cubic_terms(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.stack([np.ones_like(u), u, w, u * u, u * w, w * w,
                     u ** 3, u * u * w, u * w * w, w ** 3], axis=1)
