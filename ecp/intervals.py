r"""Prediction intervals and the learned remaining-energy scale, calibrated on past trips.

* :class:`ErrorQuantiles`: a split-conformal P10/P90 of the trip energy by trip progress,
  from the relative errors of a prediction against the trips' final energies.
* :class:`RemainingScale`: the per-line factor on the predicted remaining energy that the
  line's trips needed (the median of (E_final - E_consumed) / E_remaining).
* :func:`cross_fitted`: residuals taken out of sample, each group (a run, a day) scored by
  models fitted on the other groups only. In-sample residuals are too small and an interval
  calibrated on them under-covers new trips.

Pure numpy; nothing here knows which prediction produced the numbers it calibrates.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Hashable, Iterable, Sequence, TypeVar

import numpy as np

from .errors import InputError

#: Fewest calibration trips for an interval: below it there is none, not a guessed one.
MIN_INTERVAL_TRIPS = 3

T = TypeVar("T")
M = TypeVar("M")
R = TypeVar("R")


def _conformal_level(q: float, n: int, upper: bool) -> float:
    r"""Split-conformal quantile level for n calibration values: :math:`\lceil (n+1) q \rceil / n`
    above, :math:`\lfloor (n+1) q - 1 \rfloor / n` below, clipped to [0, 1]."""
    if upper:
        return min(1.0, np.ceil((n + 1) * q) / n)
    return max(0.0, np.floor((n + 1) * q - 1) / n)


@dataclass(frozen=True)
class ErrorQuantiles:
    """Quantiles of the relative error (E_final - E_pred) / E_pred by trip progress.

    ``low`` and ``high`` hold one value per progress bin (``edges`` has one more value).
    """

    edges: np.ndarray
    low: np.ndarray
    high: np.ndarray
    q_low: float
    q_high: float
    n_trips: int

    def __post_init__(self) -> None:
        # the lookup's tables, once: interior edges and the factors on the prediction
        object.__setattr__(self, "_interior", np.asarray(self.edges, float)[1:-1])
        object.__setattr__(self, "_factor_low", 1.0 + np.asarray(self.low, float))
        object.__setattr__(self, "_factor_high", 1.0 + np.asarray(self.high, float))

    @classmethod
    def calibrate(cls, trips: Sequence[tuple[np.ndarray, np.ndarray, float]], *, bins: int = 10,
                  q_low: float = 0.10, q_high: float = 0.90) -> "ErrorQuantiles":
        r"""From past trips, each ``(progress [0..1] per sample, predicted E_trip per sample,
        final energy)``; every trip counts once per bin (its first sample there).

        The quantile levels get the split-conformal correction for n calibration trips,
        :math:`\lceil (n + 1) q \rceil / n`, so that a new trip is covered with probability
        at least q when past and new trips are exchangeable.
        """
        running = RunningErrorQuantiles(bins=bins, q_low=q_low, q_high=q_high)
        for progress, pred, final in trips:
            running.add(progress, pred, final)
        return running.quantiles()  # fewer than MIN_INTERVAL_TRIPS trips: InputError

    def interval(self, energy_trip_j, progress):
        """(P_low, P_high) of the trip energy for predictions made at ``progress`` [0, 1]
        (scalars or arrays)."""
        # the bin among the interior edges: below the first is bin 0, from the last on the top
        b = np.searchsorted(self._interior, progress, side="right")
        e = np.asarray(energy_trip_j, float)
        return e * self._factor_low[b], e * self._factor_high[b]


class RunningErrorQuantiles:
    """:meth:`ErrorQuantiles.calibrate` over a growing set of trips, for a service day that
    recalibrates after every completed trip.

    Each trip's per-bin errors are computed once, when it is added; calibrating from the list
    recomputed every past trip's at each call, O(n^2) over a day (a fifth of the engine's
    Python on a 1,500-trip day). :meth:`quantiles` equals ``ErrorQuantiles.calibrate`` of the
    trips added, in the order added, to the bit (the same arithmetic per trip, the same order
    statistics).
    """

    def __init__(self, *, bins: int = 10, q_low: float = 0.10, q_high: float = 0.90) -> None:
        self.edges = np.linspace(0.0, 1.0, bins + 1)
        self.q_low, self.q_high = q_low, q_high
        self._per_bin: list[list] = [[] for _ in range(bins)]
        self.n_trips = 0

    def add(self, progress, pred, final: float) -> None:
        """One more trip: progress [0..1] and predicted E_trip per sample, its final energy."""
        edges = self.edges
        prog = np.maximum.accumulate(np.asarray(progress, float))
        pred = np.asarray(pred, float)
        first = np.searchsorted(prog, edges[:-1], side="left")
        for b, i in enumerate(first):
            if i < prog.size and prog[i] < edges[b + 1] and pred[i] > 0:
                self._per_bin[b].append((final - pred[i]) / pred[i])
        self.n_trips += 1

    def quantiles(self) -> ErrorQuantiles:
        """The interval of the trips added so far (at least :data:`MIN_INTERVAL_TRIPS`)."""
        if self.n_trips < MIN_INTERVAL_TRIPS:
            raise InputError(f"ErrorQuantiles.calibrate: needs at least {MIN_INTERVAL_TRIPS} "
                             f"trips, got {self.n_trips}")
        per_bin, q_low, q_high = self._per_bin, self.q_low, self.q_high
        # order statistics, not interpolation: that is what the coverage guarantee is about
        low = np.array([np.quantile(x, _conformal_level(q_low, len(x), False), method="lower")
                        if x else 0.0 for x in per_bin])
        high = np.array([np.quantile(x, _conformal_level(q_high, len(x), True), method="higher")
                         if x else 0.0 for x in per_bin])
        return ErrorQuantiles(self.edges, low, high, q_low, q_high, self.n_trips)


@dataclass(frozen=True)
class RemainingScale:
    r"""How much more (k > 1) or less the line's trips needed than the model predicted for the
    rest of the trip: the median over past trips of (E_final - E_consumed) / E_remaining.

    What it corrects is whatever the model misses every trip of the line alike: regeneration
    limits, the drivers, losses the map does not have. Applied as
    :math:`E_{trip} = E_{consumed} + k \, E_{remaining}`.
    """

    value: float
    n_trips: int

    @classmethod
    def calibrate(cls, trips: Sequence[tuple[np.ndarray, np.ndarray, float]],
                  min_share: float = 0.2) -> "RemainingScale":
        """From past trips, each ``(E_consumed per sample, E_trip per sample, final energy)``;
        samples where less than ``min_share`` of the trip remains are left out (the ratio of
        two small numbers says little)."""
        ks = []
        for consumed, trip, final in trips:
            c = np.asarray(consumed, float)
            rem = np.asarray(trip, float) - c
            sel = rem > min_share * final
            if sel.any():
                ks.append(float(np.median((final - c[sel]) / rem[sel])))
        if not ks:
            raise InputError("RemainingScale.calibrate: no trip with a usable remaining energy")
        return cls(float(np.median(ks)), len(ks))

    def apply(self, consumed_j, trip_j):
        """E_consumed + k (E_trip - E_consumed) [J] (scalars or arrays)."""
        c = np.asarray(consumed_j, float)
        return c + self.value * (np.asarray(trip_j, float) - c)


def cross_fitted(items: Sequence[T], group_of: Callable[[T], Hashable],
                 fit_on: Callable[[list[T]], M], score: Callable[[T, M], Iterable[R]]) -> list[R]:
    """Out-of-sample scores: each item scored by ``fit_on`` the items of the other groups.

    Fewer than two groups give no scores (an item would teach the model it is scored with).
    ``score(item, model)`` yields the rows of one item (none where the model cannot score it).
    """
    groups = sorted({group_of(x) for x in items}, key=str)
    rows: list[R] = []
    if len(groups) < 2:
        return rows
    for g in groups:
        model = fit_on([x for x in items if group_of(x) != g])
        for x in items:
            if group_of(x) == g:
                rows.extend(score(x, model))
    return rows
