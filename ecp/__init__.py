"""On-line energy consumption prediction (ECP) for battery-electric buses.

The model of Jacobs et al., "On-line Test of a Real-Time Velocity Prediction for E-bus Energy
Consumption Estimation": map matching (eq. 1), velocity-profile prediction (2-8),
longitudinal dynamics with a powertrain loss map (9-13), consumed energy (14), trip energy
(15), PE and WAPE (16-17), with the parameters of Table I. Pure: no SUMO here.
"""
from .batch import remaining_energy_along_j, remaining_energy_batch_j
from .energy import inverter_power_w, remaining_energy_j, segment_energy_j, wheel_force_n
from .errors import InputError
from .geo import Projection
from .loss import DriveLine, LossMap, drive_line_loss_w, synthetic_loss_map
from .matching import Match, RouteTracker, match_nearest
from .metrics import prediction_error, wape_percent
from .online import ECPEstimate, ECPFlag, OnlineECP
from .params import BusParams
from .route import Route
from .velocity import VelocityProfile, predict_velocity

__all__ = [
    "BusParams", "DriveLine", "ECPEstimate", "ECPFlag", "InputError", "LossMap", "Match",
    "OnlineECP", "Projection", "Route", "RouteTracker", "VelocityProfile", "drive_line_loss_w",
    "inverter_power_w", "match_nearest", "predict_velocity", "prediction_error",
    "remaining_energy_along_j", "remaining_energy_batch_j", "remaining_energy_j",
    "segment_energy_j", "synthetic_loss_map", "wape_percent",
    "wheel_force_n",
]
