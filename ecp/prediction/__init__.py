"""Prediction modes beyond the paper, learned from the lines' recent trips, behind one
interface (:class:`PredictionMode`) in one registry (:func:`prediction_mode`).

Pure: numpy and pandas over what an operator records of a trip; no libsumo, nothing from
``scenarios``. See ``docs/modes.md`` for the interface and how to add a mode.

* :mod:`.samples`: :class:`TripSeries` (a completed trip), :class:`Samples` (ECP outputs).
* :mod:`.steps`: the corrections, each written once over arrays of samples.
* :mod:`.modes`: :class:`PredictionMode`, :class:`ComposedMode`, the registry, the modes.
* :mod:`.line_model`, :mod:`.fitting`: what the lines' trips teach; cross-fitted intervals.
* :mod:`.online`: :class:`OnlinePredictor`, the mode during a service day.
"""
from .driver_fit import DriverLimits, fit_driver_limits, phase_accelerations_mps2
from .fitting import (BASES, INTERVAL_MODES, Models, PriorOf, battery_j, calibration_rows, fit,
                      fit_line, fit_lines, fitted_params)
from .line_model import LineModel, paper_ecp_of
from .modes import (ADAPTIVE, CALIBRATED, CALIBRATED_PACED, CALIBRATED_UNSCALED, DWELL_AUX, PAPER,
                    PAPER_FITTED, PAPER_FITTED_DRIVER, PREDICTION_MODES, TRAFFIC_AWARE,
                    ComposedMode, PredictionMode, prediction_mode, register, registered_names,
                    with_step)
from .online import ModePrediction, OnlineModes, OnlinePredictor, Predictor
from .samples import (ADAPTIVE_COLUMNS, ECP_VARIANTS, RECORDED_COLUMNS, Samples, TripSeries)
from .steps import (PACE_PRIOR_S, AdaptiveOutputs, LearnedScale, LiveDelay, LoadAndDwellAhead,
                    OwnPace, RefittedECP, Step, UnexpectedStopsAhead, pace_ratio)

__all__ = [
    "ADAPTIVE", "ADAPTIVE_COLUMNS", "AdaptiveOutputs", "BASES", "CALIBRATED", "CALIBRATED_PACED",
    "CALIBRATED_UNSCALED", "ComposedMode", "DWELL_AUX", "DriverLimits", "ECP_VARIANTS",
    "INTERVAL_MODES", "PAPER_FITTED", "PAPER_FITTED_DRIVER", "RefittedECP", "fit_driver_limits",
    "fitted_params", "phase_accelerations_mps2",
    "LearnedScale", "LineModel", "LiveDelay", "LoadAndDwellAhead", "ModePrediction", "Models",
    "OnlineModes", "OnlinePredictor", "OwnPace", "PACE_PRIOR_S", "PAPER", "PREDICTION_MODES",
    "PredictionMode", "Predictor",
    "PriorOf", "RECORDED_COLUMNS", "Samples", "Step", "TRAFFIC_AWARE", "TripSeries",
    "UnexpectedStopsAhead", "battery_j", "calibration_rows", "fit", "fit_line", "fit_lines",
    "pace_ratio", "paper_ecp_of", "prediction_mode", "register", "registered_names", "with_step",
]
