"""Prediction modes beyond the paper, learned from the lines' recent trips: the pure models of
:mod:`ecp.history`, :mod:`ecp.dwell` and :mod:`ecp.adaptive` applied to what an operator
records of a trip (a :class:`TripSeries`).

* ``paper``: the seed paper's on-line ECP.
* ``traffic_aware``: plus the expected extra energy and time of the unexpected stops (signals,
  queues) that the line's recent trips made at the places still ahead, on the signal programs
  as a prior (so that it predicts before the first trip). The live probe speeds' congestion
  delay (:mod:`scenarios.live_traffic`) is evaluated as a variant on top.
* ``adaptive``: the ECP with rolling resistance, mass, driver limits and regeneration limit
  estimated on-line from the bus's own U I (:class:`ecp.adaptive.AdaptiveECP`, run in the
  co-simulation beside the paper's).
* ``dwell_aux``: the paper's traction energy corrected for the passenger load expected at the
  stops ahead, and a remaining time that includes the expected dwell at those stops, so that
  the auxiliaries' (HVAC) energy over the rest of the trip is predicted.
* ``calibrated``: ``traffic_aware`` and ``dwell_aux`` together, the remaining energy scaled by
  the line's learned :class:`ecp.history.RemainingScale`, and a P10/P90 interval from
  :class:`ecp.history.ErrorQuantiles` calibrated out of sample (cross-fitted by run offline,
  prequentially on-line).

Energies come on two bases. *Traction* is what the paper predicts (the traction inverter's
U I). *Battery* adds the auxiliaries, measured by the BMS as battery minus traction power,
over the elapsed and the predicted remaining time: that is what a dispatcher plans with.

"Recent trips" are trips an operator has before the prediction: in the evaluation, runs with
other seeds at the same time of day and traffic level; in a service day, the day's completed
trips. Nothing is learned from the trip predicted.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Optional, Sequence

import numpy as np
import pandas as pd

from ecp.dwell import (StopHistory, battery_trip_energy_j, free_mass_sensitivity_j_per_kg,
                       mass_corrected_remaining_j, sensitivity_mass_kg)
from ecp.errors import InputError
from ecp.history import (MASS_STEP_KG, ErrorQuantiles, LineHistory, RemainingScale,
                         traffic_aware_series)
from ecp.online import OnlineECP
from ecp.route import Route

MODES = ("paper", "traffic_aware", "adaptive", "dwell_aux", "calibrated")
#: Fewest past trips (all lines) for an interval: below it there is none, not a guessed one.
MIN_INTERVAL_TRIPS = 3
#: Columns of a recorded trace the modes need (``*_adaptive`` ones only for that mode).
TRACE_COLUMNS = ("trip_id", "line_id", "time_s", "speed_mps", "distance_true_m", "distance_ecp_m",
                 "mass_ecp_kg", "energy_consumed_j", "energy_trip_j", "time_remaining_s",
                 "hv_power_true_w", "traction_power_true_w")
ADAPTIVE_COLUMNS = ("energy_trip_adaptive_j", "time_remaining_adaptive_s")


@dataclass(frozen=True)
class TripSeries:
    """What the operator recorded of one completed trip, one value per sample (SI units).

    ``distance_m`` is the ECP's matched distance from the route's start; ``aux_power_w`` the
    BMS-measured auxiliary power (battery minus traction power, mean over the trip).
    """

    line_id: str
    time_s: np.ndarray
    distance_m: np.ndarray
    speed_mps: np.ndarray
    mass_kg: np.ndarray
    energy_consumed_j: np.ndarray
    energy_trip_j: np.ndarray
    time_remaining_s: np.ndarray
    aux_power_w: float
    energy_trip_adaptive_j: Optional[np.ndarray] = None
    time_remaining_adaptive_s: Optional[np.ndarray] = None
    group: str = ""  #: the run (day) the trip belongs to: the unit of cross-fitting

    def __post_init__(self) -> None:
        n = np.shape(self.time_s)
        for name in ("distance_m", "speed_mps", "mass_kg", "energy_consumed_j", "energy_trip_j",
                     "time_remaining_s"):
            if np.shape(getattr(self, name)) != n:
                raise InputError(f"TripSeries.{name}: {np.shape(getattr(self, name))} samples, "
                                 f"time_s has {n}")
        if len(n) != 1 or n[0] < 2:
            raise InputError(f"TripSeries of line {self.line_id!r}: needs at least 2 samples")
        if not (np.isfinite(self.aux_power_w) and self.aux_power_w >= 0):
            raise InputError(f"TripSeries.aux_power_w: must be finite and >= 0, got {self.aux_power_w!r}")

    @property
    def elapsed_s(self) -> np.ndarray:
        return self.time_s - self.time_s[0]

    @property
    def final_traction_j(self) -> float:
        return float(self.energy_consumed_j[-1])

    @property
    def final_battery_j(self) -> float:
        return self.final_traction_j + self.aux_power_w * float(self.elapsed_s[-1])

    @classmethod
    def from_trace(cls, g: pd.DataFrame, group: str = "") -> "TripSeries":
        """From one trip's rows of a co-simulation trace (see :data:`TRACE_COLUMNS`)."""
        aux = float(np.mean(g["hv_power_true_w"].to_numpy() - g["traction_power_true_w"].to_numpy()))
        ada = {k: g[k].to_numpy(float) for k in ADAPTIVE_COLUMNS if k in g}
        return cls(str(g["line_id"].iloc[0]), g["time_s"].to_numpy(float),
                   g["distance_ecp_m"].to_numpy(float), g["speed_mps"].to_numpy(float),
                   g["mass_ecp_kg"].to_numpy(float), g["energy_consumed_j"].to_numpy(float),
                   g["energy_trip_j"].to_numpy(float), g["time_remaining_s"].to_numpy(float),
                   max(aux, 0.0), ada.get("energy_trip_adaptive_j"),
                   ada.get("time_remaining_adaptive_s"), group)

    @classmethod
    def from_samples(cls, line_id: str, s: dict, aux_power_w: float, group: str = "") -> "TripSeries":
        """From a :meth:`scenarios.cosim.trips.TripLog.samples` dict."""
        return cls(line_id, s["time_s"], s["distance_ecp_m"], s["speed_mps"], s["mass_kg"],
                   s["energy_consumed_j"], s["energy_trip_j"], s["time_remaining_s"],
                   float(aux_power_w), s.get("energy_trip_adaptive_j"),
                   s.get("time_remaining_adaptive_s"), group)


@dataclass
class LineModel:
    """What one line's recent trips taught (and the paper ECP of the line, whose remaining
    energy at a second mass gives the mass sensitivity)."""

    route: Route
    history: LineHistory
    stops: StopHistory
    scale: Optional[RemainingScale]
    ecp: OnlineECP

    def mass_corrected(self, distance_m, speed_mps, mass_kg, remaining_j):
        """The remaining energy at the mass expected over the stops ahead (ecp.dwell), along
        a series of samples."""
        d = np.asarray(distance_m, float)
        m = np.asarray(mass_kg, float)
        ahead = self.stops.mass_ahead_series(d, m)
        idx = self.point_index(d)
        v = np.maximum(np.nan_to_num(np.asarray(speed_mps, float)), 0.0)
        sens = np.zeros(d.size)
        # one sensitivity table per (mass on board, direction): the mass changes at stops only
        need = np.abs(ahead - m) > 1.0
        keys = np.stack([m, np.sign(ahead - m)], axis=1)
        for mass, sign in np.unique(keys[need], axis=0):
            sel = need & (m == mass) & (np.sign(ahead - m) == sign)
            sens[sel] = free_mass_sensitivity_j_per_kg(self.ecp, idx[sel], float(mass),
                                                       toward_kg=float(mass + sign),
                                                       speed_mps=v[sel])
        return mass_corrected_remaining_j(remaining_j, m, ahead, sens)

    def point_index(self, distance_m):
        return np.clip(np.searchsorted(self._d0, distance_m, side="right") - 1, 0, self._d0.size - 1)

    def __post_init__(self) -> None:
        self._d0 = self.route.distance_m - self.route.distance_m[0]
        self._lists: dict = {}  # the on-line path's lookup tables as Python lists, by need

    def _table(self, key, build):
        hit = self._lists.get(key)
        if hit is None:
            hit = self._lists[key] = build()
        return hit

    def predict_one(self, mode: str, distance_m: float, speed_mps: float, mass_kg: float,
                    consumed_j: float, paper_trip_j: float, paper_time_s: float) -> tuple[float, float]:
        """:func:`predict_arrays` for one sample, in a few binary searches on cached Python
        lists (the on-line path: no arrays built per call, a few microseconds)."""
        e, t = paper_trip_j, paper_time_s
        x = distance_m
        if mode in ("dwell_aux", "calibrated"):
            zone, dwell, moment = self._table("stops", lambda: tuple(
                a.tolist() for a in self.stops.suffix_sums()))
            j = bisect.bisect_right(zone, x)
            rest = self.route.length_m - x
            ahead = mass_kg + moment[j] / rest if rest > 0.0 else mass_kg
            if abs(ahead - mass_kg) > 1.0:
                m = sensitivity_mass_kg(mass_kg)
                sign = -1.0 if ahead < mass_kg else 1.0
                sens, kin = self._table(("sens", m, sign), lambda: self._sensitivity_lists(m, sign))
                d0 = self._table("d0", self._d0.tolist)
                i = min(max(bisect.bisect_right(d0, x) - 1, 0), len(d0) - 1)
                v = max(speed_mps, 0.0)
                half_meff = 0.5 * self.ecp.params.effective_mass_factor
                e = e + (sens[i] + kin[i] - half_meff * v * v) * (ahead - mass_kg)
            t = t + dwell[j]
        if mode in ("traffic_aware", "calibrated"):
            m = MASS_STEP_KG * round(mass_kg / MASS_STEP_KG)
            places, es, ts = self._table(("ta", m), lambda: tuple(
                np.asarray(a).tolist() for a in self.history.extra(m)))
            k = bisect.bisect_right(places, x + 0.5 * self.history.bin_m)
            e, t = e + es[k], t + ts[k]
        if mode == "calibrated" and self.scale is not None:
            e = consumed_j + self.scale.value * (e - consumed_j)
        return e, t

    def _sensitivity_lists(self, mass_kg: float, sign: float):
        idx = np.arange(self._d0.size)
        sens = free_mass_sensitivity_j_per_kg(self.ecp, idx, mass_kg, toward_kg=mass_kg + sign)
        kin = 0.5 * self.ecp.params.effective_mass_factor * self.ecp._free_speed ** 2
        return sens.tolist(), kin.tolist()


@dataclass
class Models:
    """The learned models of all lines, and the intervals by (mode, basis) where there were
    enough past trips to calibrate them (basis "traction" or "battery")."""

    lines: dict[str, LineModel]
    quantiles: dict = field(default_factory=dict)
    n_calibration: int = 0

    def interval(self, mode: str, basis: str, energy_j, progress):
        """(P10, P90) of a mode's prediction, or None without a calibrated interval."""
        q = self.quantiles.get((mode, basis))
        return None if q is None else q.interval(energy_j, progress)


#: (line) -> the signal-program places of the line (``sumo_nets.signals.signal_places``) or None
PriorOf = Callable[[str], Optional[tuple]]


def signal_prior_of(built, route_of: Callable[[str], Route]) -> PriorOf:
    """The lines' signal programs as the stop prior (:func:`sumo_nets.signals.signal_places`)."""
    from sumo_nets.signals import line_signals, signal_places

    cache: dict[str, tuple] = {}

    def prior_of(line: str) -> tuple:
        if line not in cache:
            cache[line] = signal_places(line_signals(built, line), route_of(line))
        return cache[line]

    return prior_of


def fit_lines(route_of: Callable[[str], Route], trips: Sequence[TripSeries],
              prior_of: Optional[PriorOf] = None, lines: Sequence[str] = ()) -> dict[str, LineModel]:
    """Per line: unexpected-stop history (on the signal-program prior from ``prior_of``, if
    given), bus-stop dwell and load history, remaining scale. ``lines`` adds lines without
    trips (their models are the prior alone)."""
    by_line: dict[str, list[TripSeries]] = {line: [] for line in lines}
    for rec in trips:
        by_line.setdefault(rec.line_id, []).append(rec)
    out = {}
    for line, recs in by_line.items():
        route = route_of(line)
        prior = prior_of(line) if prior_of is not None else None
        hist, stops = LineHistory(route, prior=prior), StopHistory(route)
        for r in recs:
            hist.add_trip(r.distance_m, r.speed_mps, r.time_s)
            stops.add_trip(r.distance_m, r.speed_mps, r.time_s, r.mass_kg)
        model = LineModel(route, hist, stops, None, _paper_ecp(route))
        unscaled = [series(r, "calibrated", model)[0] for r in recs]
        try:
            model.scale = RemainingScale.calibrate([(r.energy_consumed_j, e, r.final_traction_j)
                                                    for r, e in zip(recs, unscaled)])
        except InputError:
            model.scale = None
        out[line] = model
    return out


_ECPS: dict = {}


def _paper_ecp(route: Route) -> OnlineECP:
    key = id(route)
    if key not in _ECPS:
        _ECPS[key] = (route, OnlineECP(route))  # the route is kept so that its id stays unique
    return _ECPS[key][1]


def series(rec: TripSeries, mode: str, model: Optional[LineModel]):
    """A mode's traction E_trip [J] and remaining time [s] along a trip's samples."""
    return predict_arrays(mode, model, rec.distance_m, rec.speed_mps, rec.mass_kg,
                          rec.energy_consumed_j, rec.energy_trip_j, rec.time_remaining_s,
                          rec.energy_trip_adaptive_j, rec.time_remaining_adaptive_s)


def predict_arrays(mode: str, model: Optional[LineModel], distance_m, speed_mps, mass_kg,
                   consumed_j, paper_trip_j, paper_time_s, adaptive_trip_j=None,
                   adaptive_time_s=None):
    """The mode's (traction E_trip [J], remaining time [s]) from the paper ECP's outputs.

    Arrays of equal length (one per sample). ``model`` None (a line without past trips) gives
    the paper's values for the learned modes: there is nothing to add yet.
    """
    if mode not in MODES:
        raise InputError(f"prediction mode {mode!r} unknown (known: {', '.join(MODES)})")
    e = np.asarray(paper_trip_j, float)
    t = np.asarray(paper_time_s, float)
    if mode == "paper":
        return e, t
    if mode == "adaptive":
        if adaptive_trip_j is None or adaptive_time_s is None:
            raise InputError("prediction mode 'adaptive': the trace has no adaptive ECP columns "
                             f"({', '.join(ADAPTIVE_COLUMNS)}); run the co-simulation with it")
        return np.asarray(adaptive_trip_j, float), np.asarray(adaptive_time_s, float)
    if model is None:
        return e, t
    d = np.asarray(distance_m, float)
    c = np.asarray(consumed_j, float)
    if mode in ("dwell_aux", "calibrated"):
        e = c + model.mass_corrected(d, speed_mps, mass_kg, e - c)
        t = t + model.stops.remaining_dwell_series(d)
    if mode in ("traffic_aware", "calibrated"):
        e, t = traffic_aware_series(model.history, d, mass_kg, e, t)
    if mode == "calibrated" and model.scale is not None:
        e = model.scale.apply(c, e)
    return e, t


def battery_j(rec_elapsed_s, aux_power_w, traction_trip_j, time_remaining_s):
    r"""Battery-basis trip energy [J]: :math:`E_{trip} + P_{aux} (t_{elapsed} + t_{remaining})`
    (:func:`ecp.dwell.battery_trip_energy_j`, with the mode's remaining time, dwell and extra
    stops included, as the drive)."""
    return battery_trip_energy_j(traction_trip_j, aux_power_w, rec_elapsed_s, time_remaining_s)


def _calibration_rows(rec: TripSeries, model: Optional[LineModel], mode: str, length_m: float):
    e, t = series(rec, mode, model)
    progress = np.clip(rec.distance_m / length_m, 0.0, 1.0)
    return ((progress, e, rec.final_traction_j),
            (progress, battery_j(rec.elapsed_s, rec.aux_power_w, e, t), rec.final_battery_j))


#: The modes the evaluation calibrates intervals for: the paper's, and the calibrated mode's.
INTERVAL_MODES = ("paper", "calibrated")


def fit(route_of: Callable[[str], Route], trips: Sequence[TripSeries],
        interval_modes: Sequence[str] = INTERVAL_MODES, prior_of: Optional[PriorOf] = None) -> Models:
    """Fit the line models on all ``trips``; calibrate the intervals cross-fitted by group.

    The residual of a trip is taken with models fitted on the other groups' trips only (its
    own day never teaches the model it is scored with): in-sample residuals are too small and
    the interval would under-cover new trips.
    """
    lines = fit_lines(route_of, trips, prior_of)
    groups = sorted({r.group for r in trips})
    rows: dict[str, list] = {m: [] for m in interval_modes}
    if len(groups) >= 2:
        for grp in groups:
            other = fit_lines(route_of, [r for r in trips if r.group != grp], prior_of)
            for r in trips:
                if r.group == grp and r.line_id in other:
                    for m in interval_modes:
                        rows[m].append(_calibration_rows(r, other[r.line_id], m,
                                                         route_of(r.line_id).length_m))
    models = Models(lines)
    for m in interval_modes:
        _with_quantiles(models, m, rows[m])
    return models


def _with_quantiles(models: Models, mode: str, rows) -> Models:
    models.n_calibration = len(rows)
    for k, basis in enumerate(("traction", "battery")):
        if len(rows) >= MIN_INTERVAL_TRIPS:
            models.quantiles[(mode, basis)] = ErrorQuantiles.calibrate([r[k] for r in rows])
        else:
            models.quantiles.pop((mode, basis), None)
    return models


class ModePrediction(NamedTuple):
    """One on-line prediction of a mode for a bus on a trip (battery basis, SI). A NamedTuple:
    it is built on every call of the on-line path."""

    energy_trip_j: float
    energy_trip_p90_j: Optional[float]
    time_remaining_s: float


@dataclass
class OnlineModes:
    """A mode's predictions during a service day, learning from the day's completed trips.

    Each completed trip is scored (for the interval) with the models as they were before it
    (prequential, out of sample), then taught to its line's models. Every mode gets an
    interval once :data:`MIN_INTERVAL_TRIPS` trips are scored; before that, none.
    In the ``adaptive`` mode the bus's own ECP is the adaptive one, so its estimates are used
    as they come. With ``prior_of`` (the lines' signal programs), the learned modes predict from
    that prior before a line's first completed trip of the day. With ``live``, the traffic-aware
    modes add the live congestion delay to the remaining time; the interval is calibrated on
    the predictions without it.
    """

    mode: str
    route_of: Callable[[str], Route]
    prior_of: Optional[PriorOf] = None
    #: live probe speeds (:class:`scenarios.live_traffic.LiveTraffic`): the traffic-aware
    #: modes add its congestion delay to the remaining time
    live: Optional[object] = None
    trips: list = field(default_factory=list)
    models: Models = field(default_factory=lambda: Models({}))
    _rows: list = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError(f"prediction mode {self.mode!r} unknown (known: {', '.join(MODES)})")
        self._base = "paper" if self.mode in ("paper", "adaptive") else self.mode
        self._length_m: dict[str, float] = {}
        self._q_lists: tuple = (None, [], [])

    def trip_done(self, rec: TripSeries) -> None:
        model = self.models.lines.get(rec.line_id)
        self._rows.append(_calibration_rows(rec, model, self._base,
                                            self.route_of(rec.line_id).length_m))
        _with_quantiles(self.models, self._base, self._rows)
        if self._base != "paper":
            self.trips.append(rec)
            mine = [r for r in self.trips if r.line_id == rec.line_id]
            self.models.lines.update(fit_lines(self.route_of, mine, self.prior_of))
            if self.live is not None and rec.line_id in self.live.lines:
                from scenarios.live_traffic import usual_bus_times_s
                try:
                    self.live.set_usual_bus_times(rec.line_id, usual_bus_times_s(
                        self.live.lines[rec.line_id], [(r.distance_m, r.time_s) for r in mine]))
                except InputError:
                    pass  # no trip of the line covered its route: no usual times yet

    def predict(self, line_id: str, est, elapsed_s: float, aux_power_w: float) -> ModePrediction:
        """From the bus's current ECP estimate (an :class:`ecp.online.ECPEstimate`)."""
        model = self.models.lines.get(line_id)
        if model is None and self.prior_of is not None and self._base != "paper":
            # before the line's first trip of the day: the signal programs alone
            model = self.models.lines[line_id] = fit_lines(self.route_of, [], self.prior_of,
                                                           [line_id])[line_id]
        if model is None or self._base == "paper":
            e, t = est.energy_trip_j, est.time_remaining_s
        else:
            e, t = model.predict_one(self._base, est.distance_m, est.speed_mps, est.mass_kg,
                                     est.energy_consumed_j, est.energy_trip_j, est.time_remaining_s)
        if self.live is not None and self._base in ("traffic_aware", "calibrated"):
            t = t + self.live.delay_s(line_id, est.distance_m)
        e_b = e + aux_power_w * (elapsed_s + t)  # battery_j, unchecked: the per-call path
        q = self.models.quantiles.get((self._base, "battery"))
        p90 = None
        if q is not None:
            length = self._length_m.get(line_id)
            if length is None:
                length = self._length_m[line_id] = self.route_of(line_id).length_m
            progress = min(max(est.distance_m / length, 0.0), 1.0)
            if self._q_lists[0] is not q:
                self._q_lists = (q, q.edges.tolist(), q.high.tolist())
            _, edges, high = self._q_lists
            b = min(max(bisect.bisect_right(edges, progress) - 1, 0), len(high) - 1)
            p90 = e_b * (1.0 + high[b])
        return ModePrediction(e_b, p90, t)
