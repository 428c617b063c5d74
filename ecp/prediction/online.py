"""A prediction mode during a service day: predicts from the bus's on-line ECP estimate and
learns from the day's completed trips (what the dispatcher reads)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Optional, Protocol

import numpy as np

from ecp.intervals import RunningErrorQuantiles
from ecp.route import Route

from .fitting import BASES, Models, PriorOf, battery_j, calibration_rows, fit_lines
from .modes import PredictionMode, with_step
from .modes import prediction_mode as mode_named
from .samples import Samples, TripSeries
from .steps import LiveDelay


class ModePrediction(NamedTuple):
    """One on-line prediction of a mode for a bus on a trip (SI). ``energy_trip_j`` is on the
    battery basis (traction plus auxiliaries: what a dispatcher plans with); the P10/P90 are
    None until the mode has a calibrated interval. A NamedTuple: built on every call."""

    energy_trip_j: float
    energy_trip_p90_j: Optional[float]
    time_remaining_s: float
    energy_trip_traction_j: float = float("nan")
    energy_trip_p10_j: Optional[float] = None


class Predictor(Protocol):
    """What a dispatcher's executor calls: learn from a completed trip, predict from the bus's
    current ECP estimate (an :class:`ecp.online.ECPEstimate`)."""

    def trip_done(self, rec: TripSeries) -> None: ...

    def predict(self, line_id: str, est, elapsed_s: float, aux_power_w: float) -> ModePrediction: ...


class LiveSource(Protocol):
    """Live probe speeds (:class:`scenarios.live_traffic.LiveTraffic`)."""

    lines: dict

    def delay_s(self, line_id: str, distance_m: float) -> float: ...

    def learn_usual_bus_times(self, line_id: str, trips) -> None: ...


@dataclass
class OnlinePredictor:
    """A mode's predictions during a service day, learning from the day's completed trips.

    Each completed trip is scored (for the interval) with the models as they were before it
    (prequential, out of sample), then taught to its line's models. Every mode gets an
    interval once :data:`ecp.intervals.MIN_INTERVAL_TRIPS` trips are scored; before that,
    none. The bus's ECP is the mode's ``ecp_variant`` (the adaptive one in the ``adaptive``
    mode), so its estimates enter as that variant's. With ``prior_of`` (the lines' signal
    programs), the learned modes predict from that prior before a line's first completed trip
    of the day. With ``live``, the modes that take it add the live congestion delay to the
    remaining time; the interval is calibrated on the predictions without it.
    """

    prediction_mode: "str | PredictionMode"  #: a registered name or a mode object
    route_of: Callable[[str], Route]
    prior_of: Optional[PriorOf] = None
    live: Optional[LiveSource] = None
    #: the buses' regeneration limit where the operator knows it [W] (``paper_fitted``)
    regen_limit_w: Optional[float] = None
    trips: list = field(default_factory=list)
    models: Models = field(default_factory=lambda: Models({}))
    #: the completed trips' calibration rows so far, one accumulator per basis (BASES)
    _calibration: tuple = field(default_factory=lambda: tuple(RunningErrorQuantiles() for _ in BASES))

    def __post_init__(self) -> None:
        self.prediction_mode = mode_named(self.prediction_mode)
        self.on_line = self.prediction_mode
        if self.live is not None and self.prediction_mode.takes_live_delay:
            live = self.live
            self.on_line = with_step(self.prediction_mode, LiveDelay(lambda x: np.array(
                [live.delay_s(x.line_id, float(d)) for d in x.distance_m])))
        self._length_m: dict[str, float] = {}

    def _length(self, line_id: str) -> float:
        length = self._length_m.get(line_id)
        if length is None:
            length = self._length_m[line_id] = self.route_of(line_id).length_m
        return length

    def trip_done(self, rec: TripSeries) -> None:
        p = self.prediction_mode
        row = calibration_rows(rec, self.models.lines.get(rec.line_id), p,
                               self._length(rec.line_id), p.ecp_variant)
        for running, part in zip(self._calibration, row):
            running.add(*part)
        self.models.calibrate_running(p, self._calibration)
        if not p.learns:
            return
        self.trips.append(rec)
        mine = [r for r in self.trips if r.line_id == rec.line_id]
        self.models.lines.update(fit_lines(self.route_of, mine, self.prior_of,
                                           regen_limit_w=self.regen_limit_w))
        if self.live is not None and rec.line_id in self.live.lines:
            self.live.learn_usual_bus_times(rec.line_id, [(r.distance_m, r.time_s) for r in mine])

    def _model(self, line_id: str):
        model = self.models.lines.get(line_id)
        if model is None and self.prior_of is not None and self.prediction_mode.learns:
            # before the line's first trip of the day: the signal programs alone
            model = self.models.lines[line_id] = fit_lines(self.route_of, [], self.prior_of,
                                                           [line_id])[line_id]
        return model

    def predict(self, line_id: str, est, elapsed_s: float, aux_power_w: float) -> ModePrediction:
        """From the bus's current ECP estimate (an :class:`ecp.online.ECPEstimate`): the
        mode's vector path at one sample."""
        x = Samples.from_estimate(line_id, est, self.prediction_mode.ecp_variant, elapsed_s)
        e, t = self.on_line.predict(self._model(line_id), x)
        e_t, t = float(e[0]), float(t[0])
        e_b = e_t + aux_power_w * (elapsed_s + t)  # battery_j, unchecked: the per-call path
        q = self.models.quantiles_of(self.prediction_mode, "battery")
        if q is None:
            return ModePrediction(e_b, None, t, e_t, None)
        progress = min(max(est.distance_m / self._length(line_id), 0.0), 1.0)
        lo, hi = q.interval(e_b, progress)
        return ModePrediction(e_b, float(hi), t, e_t, float(lo))


#: the name the executors and ``scheduler.run`` use
OnlineModes = OnlinePredictor

__all__ = ["ModePrediction", "OnlineModes", "OnlinePredictor", "Predictor", "battery_j"]
