"""What one line's recent trips taught, and the bounded caches the lookups read."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ecp.cache import BoundedCache
from ecp.dwell import StopHistory, free_mass_sensitivity_j_per_kg, sensitivity_mass_kg
from ecp.history import LineHistory
from ecp.intervals import RemainingScale
from ecp.online import OnlineECP
from ecp.route import Route

from .driver_fit import DriverLimits


#: Routes whose paper ECP is kept (the lines of a network; a sweep builds a network's routes
#: once per process).
PAPER_ECPS = 32
#: The paper ECP of a route (its state-free tables give the mass sensitivity), keyed by the
#: route object itself (a Route compares by identity, and the entry holds it, so the key
#: cannot be reused while the entry lives).
_PAPER_ECP = BoundedCache(PAPER_ECPS)


def paper_ecp_of(route: Route) -> OnlineECP:
    """The paper ECP of ``route``, built once while ``route`` is among the last
    :data:`PAPER_ECPS` routes asked for."""
    return _PAPER_ECP.get_or_build(route, lambda: OnlineECP(route))


#: Sensitivity tables kept per line model: one per (mass at 50 kg, direction); a day's
#: loads visit a few dozen.
SENSITIVITY_TABLES = 64


def usual_elapsed_s(point_m: np.ndarray, trips) -> Optional[np.ndarray]:
    """Per route point (distances from the start, [m]): the mean over ``trips`` (each a
    ``(distance_m, elapsed_s)`` pair of sample arrays) of the time from departure to the
    first sample at or past the point [s], linear between samples; None without trips. A
    point beyond a trip's last sample takes its last elapsed time."""
    curves = []
    for d, t in trips:
        d = np.maximum.accumulate(np.asarray(d, float))
        curves.append(np.interp(point_m, d, np.asarray(t, float)))
    return np.mean(curves, axis=0) if curves else None


@dataclass
class LineModel:
    """What one line's recent trips taught: where its buses stopped outside the bus stops
    (``history``), their dwell and load at the bus stops (``stops``), the learned remaining
    scale (None without usable trips), and the line's paper ECP (whose state-free tables give
    the remaining energy's mass sensitivity).

    ``driver``: the acceleration limits fitted from the line's trips
    (:func:`~ecp.prediction.driver_fit.fit_driver_limits`, None without trips);
    ``fitted_ecp``: the paper ECP with those limits and, where the operator knows the buses'
    regeneration limit, the loss map with it (:meth:`ecp.loss.LossMap.with_regen_limit`);
    ``fitted_driver_ecp``: the same with the driver limits only (the two are one object where
    no regeneration limit is known); ``usual_elapsed_s``: per route point, the mean time the
    line's trips took from departure to reach it [s] (:func:`usual_elapsed_s`, None without
    trips; :class:`~ecp.prediction.steps.OwnPace` reads it)."""

    route: Route
    history: LineHistory
    stops: StopHistory
    scale: Optional[RemainingScale]
    ecp: OnlineECP
    driver: Optional[DriverLimits] = None
    fitted_ecp: Optional[OnlineECP] = None
    fitted_driver_ecp: Optional[OnlineECP] = None
    usual_elapsed_s: Optional[np.ndarray] = None
    _tables: BoundedCache = field(default_factory=lambda: BoundedCache(SENSITIVITY_TABLES),
                                  repr=False)
    _pairs: BoundedCache = field(default_factory=lambda: BoundedCache(SENSITIVITY_TABLES // 2),
                                 repr=False)

    def __post_init__(self) -> None:
        self._d0 = self.route.distance_m - self.route.distance_m[0]
        self._d0.flags.writeable = False

    @property
    def point_m(self) -> np.ndarray:
        """The route points' distances from its start [m] (read-only)."""
        return self._d0

    def point_index(self, distance_m) -> np.ndarray:
        """Route point at or before each matched distance from the start [m]."""
        i = np.searchsorted(self._d0, distance_m, side="right") - 1
        return np.minimum(np.maximum(i, 0), self._d0.size - 1)  # np.clip costs 5x on 1 sample

    def sensitivity_table(self, mass_kg: float, sign: float) -> np.ndarray:
        r"""Per route point: the state-free dE_remaining/dm toward ``sign`` plus the kinetic
        term of the state-free speed, :math:`\partial E/\partial m + m_{eff}/m \, v_{free}^2/2`
        [J/kg] (:func:`ecp.dwell.free_mass_sensitivity_j_per_kg` at speed 0 adds the same
        term; the bus's own speed's is subtracted by the caller)."""
        def build():
            idx = np.arange(self._d0.size)
            sens = free_mass_sensitivity_j_per_kg(self.ecp, idx, mass_kg, toward_kg=mass_kg + sign)
            half = 0.5 * self.ecp.params.effective_mass_factor
            return sens + half * self.ecp.free_speed_mps ** 2
        return self._tables.get_or_build((float(mass_kg), float(sign)), build)

    def sensitivity_pair(self, mass_kg: float) -> np.ndarray:
        """(2, points): :meth:`sensitivity_table` toward lighter (row 0) and heavier (row 1)
        at the sensitivity mass of ``mass_kg`` (:func:`ecp.dwell.sensitivity_mass_kg`)."""
        m = sensitivity_mass_kg(mass_kg)
        return self._pairs.get_or_build(m, lambda: np.stack(
            [self.sensitivity_table(m, -1.0), self.sensitivity_table(m, 1.0)]))

    def sensitivity_rows(self, mass_kg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stacked :meth:`sensitivity_pair` tables of the distinct masses of the samples, and
        each sample's row of masses (for :func:`ecp.prediction._kernels.load_and_dwell_ahead`)."""
        if mass_kg.size == 1:
            return self.sensitivity_pair(float(mass_kg[0])), np.zeros(1, np.intp)
        distinct, row_of = np.unique(mass_kg, return_inverse=True)
        if distinct.size == 1:
            return self.sensitivity_pair(float(distinct[0])), row_of.astype(np.intp)
        return (np.concatenate([self.sensitivity_pair(float(m)) for m in distinct]),
                row_of.astype(np.intp))
