"""The TRUE vehicle (plant) of the co-simulation: pure, vectorised, SUMO-free.

Public API: :func:`draw_fleet`, :class:`TrueBus`, :class:`FleetDistributions`,
:class:`BatteryParams`, :func:`battery_step`, :func:`charge_step`, :class:`SensorParams`,
:class:`PassengerDemand`, :class:`Plant`, :class:`SumoState`, :class:`EcpInputs`,
:class:`PlantTruth`.
"""
from .battery import BatteryParams, BatteryStep, battery_step, charge_step, current_from_power
from .fleet import FleetDistributions, TrueBus, draw_bus, draw_fleet, hvac_aux_power_w
from .passengers import PassengerDemand, StopExchange, exchange
from .plant import EcpInputs, Plant, PlantTruth, SumoState
from .sensors import SensorParams, process_ecas_weight

__all__ = [
    "BatteryParams", "BatteryStep", "battery_step", "charge_step", "current_from_power",
    "FleetDistributions", "TrueBus", "draw_bus", "draw_fleet", "hvac_aux_power_w",
    "PassengerDemand", "StopExchange", "exchange",
    "EcpInputs", "Plant", "PlantTruth", "SumoState",
    "SensorParams", "process_ecas_weight",
]
