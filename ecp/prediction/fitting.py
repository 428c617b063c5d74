"""Learning the line models from recent trips, and calibrating the modes' intervals on them.

"Recent trips" are trips an operator has before the prediction: in the evaluation, runs with
other seeds at the same time of day and traffic level; in a service day, the day's completed
trips. Nothing is learned from the trip predicted: the intervals are calibrated on residuals
taken with models fitted without the trip's own group (:func:`ecp.intervals.cross_fitted`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from ecp.dwell import StopHistory, battery_trip_energy_j
from ecp.errors import InputError
from ecp.history import LineHistory
from ecp.intervals import (MIN_INTERVAL_TRIPS, ErrorQuantiles, RemainingScale, RunningErrorQuantiles,
                           cross_fitted)
from ecp.loss import LossMap
from ecp.online import OnlineECP
from ecp.params import BusParams
from ecp.route import Route

from .driver_fit import DriverLimits, fit_driver_limits
from .line_model import LineModel, paper_ecp_of, usual_elapsed_s
from .modes import (CALIBRATED, CALIBRATED_PACED, CALIBRATED_UNSCALED, PAPER, PAPER_FITTED,
                    PredictionMode, prediction_mode)
from .samples import TripSeries

#: (line) -> the signal-program places of the line (``sumo_nets.signals.signal_places``) or None
PriorOf = Callable[[str], Optional[tuple]]
#: The modes the evaluation calibrates intervals for: the paper's, the calibrated mode's, the
#: fitted paper mode's and the calibrated mode's at the trip's own pace.
INTERVAL_MODES = (PAPER, CALIBRATED, PAPER_FITTED, CALIBRATED_PACED)
#: The energy bases of a prediction: the traction inverter's (the paper's) and the battery's.
BASES = ("traction", "battery")


@dataclass
class Models:
    """The learned models of all lines, and the intervals by (mode name, basis) where there
    were enough past trips to calibrate them (basis "traction" or "battery")."""

    lines: dict[str, LineModel]
    quantiles: dict = field(default_factory=dict)
    n_calibration: int = 0

    def quantiles_of(self, mode: "str | PredictionMode", basis: str) -> Optional[ErrorQuantiles]:
        return self.quantiles.get((prediction_mode(mode).name, basis))

    def interval(self, mode: "str | PredictionMode", basis: str, energy_j, progress):
        """(P10, P90) of a mode's prediction, or None without a calibrated interval."""
        q = self.quantiles_of(mode, basis)
        return None if q is None else q.interval(energy_j, progress)

    def calibrate(self, mode: "str | PredictionMode", rows: Sequence) -> "Models":
        """The mode's intervals on both bases from :func:`calibration_rows` (none below
        :data:`ecp.intervals.MIN_INTERVAL_TRIPS` rows)."""
        running = tuple(RunningErrorQuantiles() for _ in BASES)
        for row in rows:
            for k, part in enumerate(row):
                running[k].add(*part)
        return self.calibrate_running(mode, running)

    def calibrate_running(self, mode: "str | PredictionMode",
                          running: Sequence[RunningErrorQuantiles]) -> "Models":
        """As :meth:`calibrate`, from one :class:`ecp.intervals.RunningErrorQuantiles` per
        basis (in the order of :data:`BASES`) that holds the rows so far."""
        name = prediction_mode(mode).name
        self.n_calibration = running[0].n_trips
        for k, basis in enumerate(BASES):
            if running[k].n_trips >= MIN_INTERVAL_TRIPS:
                self.quantiles[(name, basis)] = running[k].quantiles()
            else:
                self.quantiles.pop((name, basis), None)
        return self


def battery_j(elapsed_s, aux_power_w, traction_trip_j, time_remaining_s):
    r"""Battery-basis trip energy [J]: :math:`E_{trip} + P_{aux} (t_{elapsed} + t_{remaining})`
    (:func:`ecp.dwell.battery_trip_energy_j`, with the mode's remaining time, dwell and extra
    stops included, as the drive). ``aux_power_w`` [W]: a scalar or one value per sample; along
    a recorded trip the power measured so far (:attr:`TripSeries.aux_power_so_far_w`), not the
    trip's mean, which is known only at its end."""
    return battery_trip_energy_j(traction_trip_j, aux_power_w, elapsed_s, time_remaining_s)


def calibration_rows(rec: TripSeries, model: Optional[LineModel], mode: PredictionMode,
                     length_m: float, ecp_variant: str = "paper"):
    """A trip's rows for :class:`ecp.intervals.ErrorQuantiles`, traction and battery basis:
    ``(progress, predicted E_trip, final energy)`` each. The battery prediction takes the
    auxiliary power measured so far (``rec.aux_power_so_far_w``), as the scorer and the bus
    on-line do; the final battery energy the trip's own."""
    e, t = mode.predict(model, rec.samples(ecp_variant))
    progress = np.clip(rec.distance_m / length_m, 0.0, 1.0)
    return ((progress, e, rec.final_traction_j),
            (progress, battery_j(rec.elapsed_s, rec.aux_power_so_far_w, e, t), rec.final_battery_j))


def fitted_params(driver: DriverLimits, regen_limit_w: Optional[float] = None,
                  base: BusParams = BusParams()) -> BusParams:
    """``base`` (Table I) with the fitted acceleration limits and, if ``regen_limit_w`` [W]
    is given, its loss map with that regeneration limit (the base loss must then be a
    :class:`~ecp.loss.LossMap`)."""
    loss = base.loss
    if regen_limit_w is not None:
        if not isinstance(loss, LossMap):
            raise InputError("fitted_params: a regeneration limit needs a tabulated LossMap")
        loss = _regen_map(loss, float(regen_limit_w))
    return BusParams(base.rolling_coef, base.aero_coef_kg_per_m, base.effective_mass_factor,
                     driver.accel_limit_mps2, driver.decel_limit_mps2,
                     base.lateral_accel_limit_mps2, base.aux_power_w, loss)


_REGEN_MAPS: dict = {}


def _regen_map(loss: LossMap, limit_w: float) -> LossMap:
    """:meth:`LossMap.with_regen_limit`, built once per (map, limit) (a few per process)."""
    key = (id(loss), limit_w)
    hit = _REGEN_MAPS.get(key)
    if hit is None or hit[0] is not loss:
        if len(_REGEN_MAPS) > 8:
            _REGEN_MAPS.clear()
        hit = _REGEN_MAPS[key] = (loss, loss.with_regen_limit(limit_w))
    return hit[1]


def fit_line(route: Route, trips: Sequence[TripSeries], prior: Optional[tuple] = None,
             regen_limit_w: Optional[float] = None) -> LineModel:
    """One line's model: unexpected-stop history (on ``prior``, the signal-program places, if
    given), bus-stop dwell and load history, the usual time from departure to each route
    point (:attr:`LineModel.usual_elapsed_s`), the remaining scale calibrated on the
    unscaled calibrated mode's predictions (None without a usable trip), and the paper ECP
    with the acceleration limits fitted to the trips and the buses' regeneration limit
    ``regen_limit_w`` [W] where the operator knows it (None: not known)."""
    hist, stops = LineHistory(route, prior=prior), StopHistory(route)
    for r in trips:
        hist.add_trip(r.distance_m, r.speed_mps, r.time_s)
        stops.add_trip(r.distance_m, r.speed_mps, r.time_s, r.mass_kg)
    model = LineModel(route, hist, stops, None, paper_ecp_of(route))
    if trips:
        model.usual_elapsed_s = usual_elapsed_s(model.point_m,
                                                [(r.distance_m, r.elapsed_s) for r in trips])
        model.driver = fit_driver_limits([(r.time_s, r.speed_mps) for r in trips])
        model.fitted_driver_ecp = OnlineECP(route, fitted_params(model.driver))
        model.fitted_ecp = (model.fitted_driver_ecp if regen_limit_w is None else
                            OnlineECP(route, fitted_params(model.driver, regen_limit_w)))
    unscaled = [CALIBRATED_UNSCALED.predict(model, r.samples())[0] for r in trips]
    try:
        model.scale = RemainingScale.calibrate([(r.energy_consumed_j, e, r.final_traction_j)
                                                for r, e in zip(trips, unscaled)])
    except InputError:
        model.scale = None
    return model


def fit_lines(route_of: Callable[[str], Route], trips: Sequence[TripSeries],
              prior_of: Optional[PriorOf] = None, lines: Sequence[str] = (),
              regen_limit_w: Optional[float] = None) -> dict[str, LineModel]:
    """:func:`fit_line` per line of ``trips``; ``lines`` adds lines without trips (their
    models are the prior alone); ``regen_limit_w`` [W]: the buses' known regeneration limit."""
    by_line: dict[str, list[TripSeries]] = {line: [] for line in lines}
    for rec in trips:
        by_line.setdefault(rec.line_id, []).append(rec)
    return {line: fit_line(route_of(line), recs, prior_of(line) if prior_of else None,
                           regen_limit_w)
            for line, recs in by_line.items()}


def fit(route_of: Callable[[str], Route], trips: Sequence[TripSeries],
        interval_modes: Sequence["str | PredictionMode"] = INTERVAL_MODES,
        prior_of: Optional[PriorOf] = None, regen_limit_w: Optional[float] = None) -> Models:
    """Fit the line models on all ``trips``; calibrate the intervals cross-fitted by group.
    ``regen_limit_w`` [W]: the buses' regeneration limit where the operator knows it.

    The residual of a trip is taken with models fitted on the other groups' trips only (its
    own day never teaches the model it is scored with): in-sample residuals are too small and
    the interval would under-cover new trips.
    """
    modes = [prediction_mode(m) for m in interval_modes]

    def score(rec: TripSeries, other: dict):
        if rec.line_id not in other:
            return ()
        length = route_of(rec.line_id).length_m
        return [[calibration_rows(rec, other[rec.line_id], m, length) for m in modes]]

    per_trip = cross_fitted(trips, lambda r: r.group,
                            lambda rest: fit_lines(route_of, rest, prior_of,
                                                   regen_limit_w=regen_limit_w), score)
    models = Models(fit_lines(route_of, trips, prior_of, regen_limit_w=regen_limit_w))
    for k, m in enumerate(modes):
        models.calibrate(m, [rows[k] for rows in per_trip])
    return models
