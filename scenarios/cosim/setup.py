"""What an engine run depends on (:class:`EngineSetup`): a SUMO-free record of its inputs.

Kept apart from :mod:`scenarios.cosim.engine` (which starts SUMO) so that the wiring
(:mod:`scenarios.wiring`) and its tests build and compare setups without libsumo.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ecp import BusParams
from ecp.errors import InputError
from scenarios.plant import (BatteryParams, Braking, FleetDistributions, PassengerDemand,
                              SensorParams)
from scenarios.plant.external import PLANT_MODELS
from scheduler.parked import ParkedAuxRule
from sumo_nets.build import BuiltNetwork
from sumo_nets.deadheads import DeadheadPath

__all__ = ["EngineSetup"]


@dataclass(frozen=True)
class EngineSetup:
    """Everything an engine run depends on (recorded with its results).

    Parameters
    ----------
    built : the network and its lines.
    n_buses : fleet size (spares included).
    seed : seeds SUMO, the background demand and the true fleet.
    traffic : background traffic level (see :mod:`scenarios.cosim.traffic`).
    begin_s, end_s : simulated period [s after midnight]; SUMO, the background demand and a
        dispatched day (:func:`scenarios.cosim.executor.run_day`) all end at ``end_s``.
    work_dir : where the generated SUMO inputs, the SUMO log and the outputs go.
    step_length_s : SUMO step [s].
    ambient_temperature_c : drives the buses' HVAC power.
    initial_soc : SOC of every bus at begin_s [-].
    trace_every_s : sampling of the per-step trace [s]; 0 keeps no trace.
    battery : the buses' true pack (capacity, CV threshold, temperature; see
        :func:`scenarios.wiring.wire` for where a scenario sets them).
    """

    built: BuiltNetwork
    n_buses: int
    seed: int
    traffic: str
    begin_s: float
    end_s: float
    work_dir: Path
    step_length_s: float = 1.0
    ambient_temperature_c: float = 18.0
    initial_soc: float = 0.9
    trace_every_s: float = 1.0
    ecp_params: BusParams = BusParams()
    battery: BatteryParams = BatteryParams()
    sensors: SensorParams = SensorParams(current_location="traction_inverter")
    passengers: PassengerDemand = PassengerDemand()
    fleet: Optional[FleetDistributions] = None
    bus_ids: Optional[tuple[str, ...]] = None  #: names of the buses (default bus_000, ...)
    #: the buses' own ECP: "paper" (:class:`ecp.OnlineECP`) or "adaptive"
    #: (:class:`ecp.adaptive.AdaptiveECP`, learning across a bus's trips)
    ecp_mode: str = "paper"
    #: also run an adaptive ECP beside each bus's paper ECP, on the same signals, and record it
    shadow_adaptive: bool = False
    #: poll the live mean speeds on the lines' edges (probe data) this often [s]; 0: never
    probe_every_s: float = 0.0
    #: the plant's brake blending (``scenarios.plant.IDEAL_BRAKING``: the regen_limit ablation)
    braking: Braking = Braking()
    #: the SUMO bus vType's accel / decel [m/s^2]; None keeps the vType's own (driver ablation)
    driver_accel_decel_mps2: Optional[tuple[float, float]] = None
    #: hold every traffic light green for the whole run (signals ablation)
    signals_green: bool = False
    #: the truth's traction power: "testbed" (the plant's own) or a SUMO electric model
    #: ("mmpevem", "sumo_energy"; :mod:`scenarios.plant.external`)
    plant_model: str = "testbed"
    #: what a parked bus's auxiliaries draw (``[parked]``); applied by the dispatched day
    #: (:mod:`scenarios.cosim.executor`), which knows when each bus arrived and whether it is plugged in
    parked: ParkedAuxRule = ParkedAuxRule()
    #: the deadhead legs a dispatcher may send a bus on, driven in SUMO
    #: (:meth:`scenarios.cosim.engine.Engine.start_deadhead`); empty where there is one place
    deadheads: tuple[DeadheadPath, ...] = ()

    def __post_init__(self) -> None:
        if self.plant_model not in PLANT_MODELS:
            raise InputError(f"EngineSetup.plant_model: must be one of {', '.join(PLANT_MODELS)}, "
                             f"got {self.plant_model!r}")
        if self.ecp_mode not in ("paper", "adaptive"):
            raise InputError(f"EngineSetup.ecp_mode: must be 'paper' or 'adaptive', got {self.ecp_mode!r}")
        if self.bus_ids is not None and len(self.bus_ids) != self.n_buses:
            raise InputError(f"EngineSetup.bus_ids: {len(self.bus_ids)} names for {self.n_buses} buses")
        if not (isinstance(self.n_buses, int) and self.n_buses >= 1):
            raise InputError(f"EngineSetup.n_buses: must be an integer >= 1, got {self.n_buses!r}")
        if not (math.isfinite(self.begin_s) and math.isfinite(self.end_s) and self.end_s > self.begin_s):
            raise InputError(f"EngineSetup: end_s ({self.end_s}) must be after begin_s ({self.begin_s})")
        if not 0.05 <= self.step_length_s <= 5.0:
            raise InputError(f"EngineSetup.step_length_s: must be in [0.05, 5], got {self.step_length_s}")
        if not (math.isfinite(self.probe_every_s) and self.probe_every_s >= 0.0):
            raise InputError(f"EngineSetup.probe_every_s: must be >= 0, got {self.probe_every_s!r}")
        if not 0.0 <= self.initial_soc <= 1.0:
            raise InputError(f"EngineSetup.initial_soc: must be in [0, 1], got {self.initial_soc}")
