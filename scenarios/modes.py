"""Prediction modes beyond the paper, learned from the lines' recent trips and applied to the
paper-mode predictions a co-simulation recorded (see :mod:`ecp.history`).

* ``paper``: the seed paper's on-line ECP, as recorded.
* ``traffic_aware``: plus the expected extra energy of the unexpected stops (signals, queues)
  that the line's recent trips made at the places still ahead.
* ``calibrated``: ``traffic_aware`` with the remaining energy scaled by the line's learned
  :class:`ecp.history.RemainingScale`, and a P10/P90 interval from
  :class:`ecp.history.ErrorQuantiles` calibrated on the same recent trips of all lines.

"Recent trips" are trips an operator has before the day: in the evaluation, runs with other
seeds at the same time of day and traffic level. Nothing is learned from the trips evaluated.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ecp.errors import InputError
from ecp.history import ErrorQuantiles, LineHistory, RemainingScale, traffic_aware_series

MODES = ("paper", "traffic_aware", "calibrated")
#: Columns of the recorded trace the modes need.
TRACE_COLUMNS = ("trip_id", "line_id", "time_s", "speed_mps", "distance_true_m", "distance_ecp_m",
                 "mass_ecp_kg", "energy_consumed_j", "energy_trip_j")


@dataclass
class LineModel:
    history: LineHistory
    scale: RemainingScale
    quantiles: ErrorQuantiles | None


def _trips(trace: pd.DataFrame, finished: set):
    for tid, g in trace.groupby("trip_id", sort=False):
        if tid in finished:
            yield tid, g


def learn(route_of, runs: list[tuple[pd.DataFrame, set]]) -> dict[str, LineModel]:
    """Per line: stop history, remaining-energy scale and error quantiles from past trips.

    ``runs`` holds (trace, ids of its trips that drove their whole route); ``route_of(line)``
    gives a line's route.
    """
    by_line: dict[str, list] = {}
    for trace, finished in runs:
        for _, g in _trips(trace, finished):
            by_line.setdefault(g["line_id"].iloc[0], []).append(g)
    models, calibrated = {}, []
    for line, trips in by_line.items():
        hist = LineHistory(route_of(line))
        for g in trips:
            hist.add_trip(g["distance_ecp_m"], g["speed_mps"], g["time_s"])
        ta = [traffic_aware_series(hist, g["distance_ecp_m"], g["mass_ecp_kg"], g["energy_trip_j"])[0]
              for g in trips]
        finals = [float(g["energy_consumed_j"].iloc[-1]) for g in trips]
        scale = RemainingScale.calibrate([(g["energy_consumed_j"], e, f)
                                          for g, e, f in zip(trips, ta, finals)])
        length = route_of(line).length_m
        cal = [scale.apply(g["energy_consumed_j"], e) for g, e in zip(trips, ta)]
        calibrated += [(g["distance_true_m"].to_numpy() / length, c, f)
                       for g, c, f in zip(trips, cal, finals)]
        models[line] = (hist, scale)
    # the relative errors of all lines together: a line alone has too few past trips; with
    # fewer than three in all there is no interval
    quant = ErrorQuantiles.calibrate(calibrated) if len(calibrated) >= 3 else None
    return {line: LineModel(h, k, quant) for line, (h, k) in models.items()}


def predictions(g: pd.DataFrame, model: LineModel | None, length_m: float) -> dict:
    """Every mode's E_trip series for one trip's recorded samples, and the calibrated P10/P90."""
    paper = g["energy_trip_j"].to_numpy()
    if model is None:
        raise InputError(f"line {g['line_id'].iloc[0]!r}: no recent trips to learn the modes from")
    ta = traffic_aware_series(model.history, g["distance_ecp_m"], g["mass_ecp_kg"], paper)[0]
    cal = model.scale.apply(g["energy_consumed_j"], ta)
    progress = g["distance_true_m"].to_numpy() / length_m
    if model.quantiles is None:
        lo = hi = np.full(cal.size, np.nan)
    else:
        lo, hi = model.quantiles.interval(cal, progress)
    return {"paper": paper, "traffic_aware": ta, "calibrated": cal, "p10": lo, "p90": hi}
