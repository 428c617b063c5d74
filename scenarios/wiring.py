"""One mapping from a resolved scenario to every component's configuration.

:func:`wire` is the only place that reads a :class:`~scenarios.config.Scenario` apart: it
returns a :class:`Wiring` of frozen, typed configurations, one per component, each validated
by its own type (the scenario file layer only maps names and units). Everything downstream
(the instance, the plant, SUMO, the dispatchers, the prediction modes, the outputs) is built
from a :class:`Wiring`, never from the scenario, so a key reaches what it names or it is
visible here that it does not. ``tests/test_every_key.py`` checks that every key changes
the component it names.

The scenario-level parts that need the built network and the timetable (the engine's
simulated period, the bus names) are joined by :meth:`Wiring.engine_setup`.

====================  ===================================  ======================================
component             type                                 scenario keys
====================  ===================================  ======================================
name                  ``str``                              [scenario] name (labels the records)
network               ``str``                              [scenario] network
timetable             :class:`TimetableConfig`             [[lines]], [scenario] service_start/end
fleet                 :class:`FleetWiring`                 [fleet]
chargers              :class:`scheduler.model.Charger`     [[chargers]]
tariff                :class:`scheduler.model.TouTariff`   [tariff]
planner               :class:`scheduler.plan.StaticPlanConfig`   [planning], [parked], [plant.fleet]
static_dispatch       :class:`StaticDispatchConfig`        [planning] min_charge_min
dynamic               :class:`scheduler.dynamic.DynamicConfig`   [dynamic]
plant                 :class:`PlantWiring`                 [plant.*], [parked], battery_kwh,
                                                           cv_threshold_soc, initial_soc,
                                                           ambient_temperature_c
sumo                  :class:`SumoWiring`                  seed, traffic, step_length_s
day                   :class:`DayWiring`                   seed, traffic, observe_interval_s
prediction            :class:`PredictionWiring`            prediction_mode, signal_prior, probe_speeds
outputs               :class:`scenarios.config.OutputsConfig`    [outputs]
====================  ===================================  ======================================
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ecp.errors import InputError
from scenarios.config import OutputsConfig, Scenario
from scenarios.cosim.setup import EngineSetup
from scenarios.plant import BatteryParams, FleetDistributions, PassengerDemand, SensorParams
from scenarios.plant.fleet import cabin_rewarm_energy_j
from scheduler.dynamic import DynamicConfig
from scheduler.model import BatterySpec, Charger, Instance, TouTariff
from scheduler.parked import ParkedAuxRule
from scheduler.plan import StaticPlanConfig
from scheduler.timetable import HeadwayBand
from sumo_nets.build import BuiltNetwork
from sumo_nets.deadheads import deadhead_paths

__all__ = ["DayWiring", "FleetWiring", "LineTimetable", "PlantWiring", "PredictionWiring",
           "StaticDispatchConfig", "SumoWiring", "TimetableConfig", "Wiring", "wire",
           "PROBE_EVERY_S", "RUN_TAIL_S", "LEAD_S"]

#: how often the live probe speeds are polled when the scenario asks for them [s]
PROBE_EVERY_S = 30.0
#: the simulated day ends this long after the last timetabled arrival [s]: the one end time
#: of SUMO, the background demand and the dispatched day
RUN_TAIL_S = 3 * 3600.0
#: the simulation starts this long before the first departure [s]
LEAD_S = 300.0


@dataclass(frozen=True)
class LineTimetable:
    """One line's headway bands and its scheduled running time (None: the measured one)."""

    line_id: str
    bands: tuple[HeadwayBand, ...]
    running_time_s: Optional[float]


@dataclass(frozen=True)
class TimetableConfig:
    """The lines' headways and the service window that selects the departures."""

    lines: tuple[LineTimetable, ...]
    service_start_s: float
    service_end_s: float

    def keeps(self, departure_s: float) -> bool:
        """Whether a departure lies in the service window ``[start, end)``."""
        return self.service_start_s <= departure_s < self.service_end_s


@dataclass(frozen=True)
class FleetWiring:
    """The operator's fleet: buses, spares, depot (None: the lines' terminal), pack limits."""

    buses: int
    spares: int
    depot: Optional[str]
    min_turnaround_s: float
    battery: BatterySpec


@dataclass(frozen=True)
class StaticDispatchConfig:
    """The static dispatcher's knobs (it executes the plan; charging slots shorter than
    ``min_charge_s`` are not plugged in, as the planner assumed)."""

    min_charge_s: float


@dataclass(frozen=True)
class PlantWiring:
    """The true buses: pack, per-bus distributions, sensors, passengers, start SOC."""

    battery: BatteryParams
    fleet: FleetDistributions
    sensors: SensorParams
    passengers: PassengerDemand
    initial_soc: float
    #: where the true traction power comes from: the testbed's powertrain or a SUMO model
    model: str = "testbed"
    #: what a parked bus's auxiliaries draw (``[parked]``; the executor applies it)
    parked: ParkedAuxRule = ParkedAuxRule()


@dataclass(frozen=True)
class SumoWiring:
    """SUMO and the background traffic."""

    seed: int
    traffic: str
    step_length_s: float
    trace_every_s: float


@dataclass(frozen=True)
class DayWiring:
    """The executor's loop: when the dispatcher observes, and what the records are tagged with."""

    seed: int
    traffic: str
    observe_interval_s: float


@dataclass(frozen=True)
class PredictionWiring:
    """What the dispatcher is told about energy and time, and which ECP each bus runs.

    ``mode``: a prediction mode of :mod:`scenarios.modes`; ``ecp_variant``: ``"paper"`` or
    ``"adaptive"`` (the adaptive mode needs the learning ECP on the bus);
    ``probe_every_s``: 0 means no live probe speeds.
    """

    mode: str
    ecp_variant: str
    signal_prior: bool
    probe_every_s: float


@dataclass(frozen=True)
class Wiring:
    """Every component's configuration for one scenario (see the module docstring);
    ``name`` labels the run's records."""

    name: str
    network: str
    timetable: TimetableConfig
    fleet: FleetWiring
    chargers: tuple[Charger, ...]
    tariff: TouTariff
    planner: StaticPlanConfig
    static_dispatch: StaticDispatchConfig
    dynamic: DynamicConfig
    plant: PlantWiring
    sumo: SumoWiring
    day: DayWiring
    prediction: PredictionWiring
    outputs: OutputsConfig
    source: str = "<scenario>"

    def engine_setup(self, built: BuiltNetwork, instance: Instance, work_dir: Path) -> EngineSetup:
        """The co-simulation of this scenario's day on ``built`` (the period from the timetable)."""
        if built.name != self.network and Path(self.network).name != built.name:
            raise InputError(f"{self.source}: [scenario] network: is {self.network!r} but the built "
                             f"network is {built.name!r}")
        tt, dh = instance.timetable, instance.deadheads
        # the day starts early enough for the longest pull-out from the depot
        pull_out_s = float(dh.time_s[dh.idx(instance.fleet.depot)].max())
        begin = float(tt.column("departure_s").min()) - LEAD_S - pull_out_s
        end = float(tt.column("arrival_s").max()) + RUN_TAIL_S
        p, s = self.plant, self.sumo
        return EngineSetup(built, len(instance.fleet.all_ids), s.seed, s.traffic, begin, end, work_dir,
                           step_length_s=s.step_length_s,
                           ambient_temperature_c=p.fleet.ambient_temperature_c,
                           initial_soc=p.initial_soc, trace_every_s=s.trace_every_s,
                           battery=p.battery, sensors=p.sensors, passengers=p.passengers, fleet=p.fleet,
                           bus_ids=instance.fleet.all_ids, ecp_mode=self.prediction.ecp_variant,
                           probe_every_s=self.prediction.probe_every_s, plant_model=p.model,
                           parked=p.parked, deadheads=deadhead_paths(built, dh.locations))


def _plant_battery(scenario: Scenario) -> BatteryParams:
    """The true pack: the operator's capacity, the chargers' CV threshold, the pack temperature.

    The chargers agree on ``cv_threshold_soc`` (:class:`Scenario` checks it); with no charger
    the pack keeps its own default threshold, which then never matters.
    """
    kw = {"nominal_energy_j": scenario.fleet.capacity_j,
          "temperature_c": scenario.plant.battery.temperature_c}
    if scenario.chargers:
        kw["cv_start_soc"] = scenario.chargers[0].cv_threshold_soc
    try:
        return BatteryParams(**kw)
    except InputError as exc:
        raise InputError(f"{scenario.source}: [plant.battery] {exc}") from None


def wire(scenario: Scenario) -> Wiring:
    """Map a resolved scenario to every component's configuration (see the module docstring)."""
    m, f = scenario.meta, scenario.fleet
    lines = tuple(LineTimetable(ln.line_id, tuple(HeadwayBand(b.start_s, b.end_s, b.headway_s)
                                                  for b in ln.headways), ln.running_time_s)
                  for ln in scenario.lines)
    chargers = tuple(Charger(c.charger_id, c.location, c.power_w, c.points, c.cv_threshold_soc, c.efficiency)
                     for c in scenario.chargers)
    plant = PlantWiring(_plant_battery(scenario), scenario.plant.fleet, scenario.plant.sensors,
                        scenario.plant.passengers, f.initial_soc, scenario.plant.model, scenario.parked)
    prediction = PredictionWiring(m.prediction_mode, "adaptive" if m.prediction_mode == "adaptive" else "paper",
                                  m.signal_prior, PROBE_EVERY_S if m.probe_speeds else 0.0)
    if not math.isfinite(scenario.outputs.trace_every_s):
        raise InputError(f"{scenario.source}: [outputs] trace_every_s: must be finite")
    return Wiring(
        name=m.name,
        network=m.network,
        timetable=TimetableConfig(lines, m.service_start_s, m.service_end_s),
        fleet=FleetWiring(f.buses, f.spares, f.depot, f.min_turnaround_s, f.battery()),
        chargers=chargers,
        tariff=TouTariff(tuple((b.start_s, b.eur_per_kwh) for b in scenario.tariff.bands)),
        # the planner books the rule the executor applies (warm layover, then standby + rewarm)
        planner=dataclasses.replace(scenario.planning, parked_rule=scenario.parked,
                                    parked_rewarm_j=cabin_rewarm_energy_j(scenario.plant.fleet)),
        static_dispatch=StaticDispatchConfig(scenario.planning.min_charge_s),
        dynamic=scenario.dynamic,
        plant=plant,
        sumo=SumoWiring(m.seed, m.traffic, m.step_length_s, scenario.outputs.trace_every_s),
        day=DayWiring(m.seed, m.traffic, m.observe_interval_s),
        prediction=prediction,
        outputs=scenario.outputs,
        source=scenario.source)
