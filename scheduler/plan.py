"""Static plan data (vehicle blocks + charging slots) and an independent plan checker."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecp.errors import InputError
from scheduler.connections import TripArrays, connect, simulate_block
from scheduler.model import Instance
from scheduler.parked import ParkedAuxRule


#: how the static plan is solved: "auto" (MILP up to ``milp_max_trips`` trips, else the
#: large-neighbourhood search of :mod:`scheduler.lns`), "milp", "lns" or "heuristic"
PLAN_METHODS = ("auto", "milp", "lns", "heuristic")
#: bounds of the planner's safety margin: below 1 it would plan with less than the predicted
#: energy, which is not a margin
SAFETY_MARGIN_RANGE = (1.0, 3.0)


@dataclass(frozen=True)
class StaticPlanConfig:
    """Knobs of the static planner (each field is a key of a scenario's ``[planning]`` table).

    safety_margin multiplies the ECP empty-road energy of every trip (a history plan takes its
    percentile as the margin: :func:`scheduler.history.plan_config_with_history`); milp_max_trips is the largest
    instance handed to the MILP (the large-neighbourhood search takes larger ones); max_gap_s drops connections with
    longer idle gaps from the MILP to keep it sparse (None keeps all); arrival_buffer_soc is the SOC
    above soc_min every trip must end with (covers execution lags of a few time steps); method is
    one of :data:`PLAN_METHODS`. The checks here are the only ones: the scenario file layer maps
    names and units and prefixes the file and table to these messages.
    parked_power_w is what a parked bus draws from its pack (auxiliaries) in the energy balance;
    charge_credit_eur_per_kwh credits every planned kWh charged, so plans charge whenever a window
    is cheaper than the credit instead of to the minimum (None: the tariff's highest price over the
    chargers' lowest efficiency, i.e. charge as much as the windows allow; 0: to the minimum).
    energy_source "history" (default) plans on a planning history's percentiles
    (:mod:`scheduler.history`): running_time_percentile, energy_percentile of the line's trips in the trip's time band, parked draw from the history;
    "ecp" on the ECP's empty-road energies of the scenario times ``safety_margin``. Planning code
    itself never reads a history: the main job (:func:`scenarios.app.prepare`) applies it to the
    instance before planning.
    """

    safety_margin: float = 1.15
    arrival_buffer_soc: float = 0.03
    min_charge_s: float = 300.0
    milp_max_trips: int = 120
    milp_time_limit_s: float = 30.0
    # HiGHS stops after this many branch-and-bound nodes: unlike the time limit, the node count
    # does not depend on the machine's load, so the same instance always gives the same plan
    milp_node_limit: int = 300
    max_gap_s: float | None = 7200.0
    fleet_weight_eur: float = 1000.0
    method: str = "auto"
    parked_power_w: float = 0.0
    charge_credit_eur_per_kwh: float | None = None
    # the default is the planning history (issue 12): plans from simulated ordinary days, as an
    # operator plans from the running times and energies of the days before
    energy_source: str = "history"
    running_time_percentile: float = 85.0
    energy_percentile: float = 95.0
    # large-neighbourhood search (scheduler.lns), the planner above milp_max_trips: the iteration
    # count fixes the plan for a seed; the time limit only cuts a run short on a slow machine
    lns_iterations: int = 100
    lns_time_limit_s: float = 55.0
    lns_destroy_blocks: int = 3
    lns_seed: int = 0
    #: ordinary days simulated for the planning history (energy_source "history")
    history_days: int = 3
    #: regular buses of the history's ordinary days (None: the scenario's ``fleet.buses``). Set
    #: it to make the history, and so the plan, independent of the fleet being evaluated: a
    #: fleet search then plans every fleet on the same measured days, as an operator plans next
    #: year's fleet from the days its present fleet ran
    history_buses: int | None = None
    #: the parked-bus rule the executor applies (``[parked]``, set by the wiring, not a
    #: ``[planning]`` key): None books ``parked_power_w`` over the whole gap
    parked_rule: ParkedAuxRule | None = field(default=None, metadata={"internal": True})
    #: energy that brings a cold cabin back to its set point [J] (wiring: the plant's cabin)
    parked_rewarm_j: float = field(default=0.0, metadata={"internal": True})

    def __post_init__(self) -> None:
        lo, hi = SAFETY_MARGIN_RANGE
        if not (np.isfinite(self.safety_margin) and lo <= self.safety_margin <= hi):
            raise InputError(f"safety_margin: must be in [{lo:g}, {hi:g}], got {self.safety_margin!r}")
        if not (np.isfinite(self.arrival_buffer_soc) and 0.0 <= self.arrival_buffer_soc <= 0.5):
            raise InputError(f"arrival_buffer_soc: must be in [0, 0.5], got {self.arrival_buffer_soc!r}")
        for name, ok in (("min_charge_s", 0.0 <= self.min_charge_s <= 36000.0),
                         ("milp_time_limit_s", 0.0 < self.milp_time_limit_s <= 86400.0),
                         ("milp_max_trips", self.milp_max_trips >= 0),
                         ("milp_node_limit", self.milp_node_limit >= 1),
                         ("lns_iterations", self.lns_iterations >= 0),
                         ("lns_time_limit_s", 0.0 < self.lns_time_limit_s <= 86400.0),
                         ("lns_destroy_blocks", self.lns_destroy_blocks >= 1),
                         ("fleet_weight_eur", self.fleet_weight_eur >= 0.0)):
            if not ok:
                raise InputError(f"{name}: out of range, got {getattr(self, name)!r}")
        if self.max_gap_s is not None and not self.max_gap_s > 0:
            raise InputError(f"max_gap_s: must be positive or None, got {self.max_gap_s!r}")
        if self.method not in PLAN_METHODS:
            raise InputError(f"method: expected one of {', '.join(PLAN_METHODS)}, got {self.method!r}")
        if not (np.isfinite(self.parked_power_w) and self.parked_power_w >= 0.0):
            raise InputError(f"parked_power_w: must be >= 0, got {self.parked_power_w!r}")
        if not (np.isfinite(self.parked_rewarm_j) and self.parked_rewarm_j >= 0.0):
            raise InputError(f"parked_rewarm_j: must be >= 0, got {self.parked_rewarm_j!r}")
        if self.parked_rule is not None and not isinstance(self.parked_rule, ParkedAuxRule):
            raise InputError(f"parked_rule: must be a ParkedAuxRule or None, got {self.parked_rule!r}")
        if self.charge_credit_eur_per_kwh is not None and not self.charge_credit_eur_per_kwh >= 0.0:
            raise InputError(f"charge_credit_eur_per_kwh: must be >= 0 or None, got {self.charge_credit_eur_per_kwh!r}")
        if not (isinstance(self.history_days, int) and 1 <= self.history_days <= 50):
            raise InputError(f"history_days: must be an integer in [1, 50], got {self.history_days!r}")
        if self.history_buses is not None and not (isinstance(self.history_buses, int)
                                                   and not isinstance(self.history_buses, bool)
                                                   and 1 <= self.history_buses <= 10_000):
            raise InputError(f"history_buses: must be an integer in [1, 10000] or absent, got {self.history_buses!r}")
        if self.energy_source not in ("ecp", "history"):
            raise InputError(f"energy_source: expected one of ecp, history, got {self.energy_source!r}")
        for name in ("running_time_percentile", "energy_percentile"):
            if not 0.0 <= getattr(self, name) <= 100.0:
                raise InputError(f"{name}: must be in [0, 100], got {getattr(self, name)!r}")


@dataclass(frozen=True)
class ChargingSlot:
    """Planned charging of ``block_id`` at ``charger_id`` before trip ``before_trip_id``."""

    block_id: int
    charger_id: str
    before_trip_id: str
    start_s: float
    end_s: float
    energy_j: float


@dataclass(frozen=True)
class Block:
    block_id: int
    trip_ids: tuple[str, ...]
    start_energy_j: tuple[float, ...]


@dataclass(frozen=True)
class FleetLowerBound:
    """Lower bounds on the fleet (:mod:`scheduler.bounds`); chain 0 where it was not computed."""

    overlap: int
    energy: int
    chain: int = 0

    @property
    def value(self) -> int:
        return max(self.overlap, self.energy, self.chain)


@dataclass(frozen=True)
class Plan:
    blocks: tuple[Block, ...]
    charging: tuple[ChargingSlot, ...]
    method: str
    status: str
    solve_time_s: float
    lower_bound: FleetLowerBound
    safety_margin: float
    objective: float
    arrival_buffer_soc: float = 0.0
    parked_power_w: float = 0.0
    parked_rule: ParkedAuxRule | None = None
    parked_rewarm_j: float = 0.0

    @property
    def fleet_size(self) -> int:
        return len(self.blocks)

    def block_of(self) -> dict[str, int]:
        return {tid: b.block_id for b in self.blocks for tid in b.trip_ids}


def planning_energy(instance: Instance, safety_margin: float) -> np.ndarray:
    return instance.timetable.column("planned_energy_j").astype(float) * safety_margin


def check_plan(plan: Plan, instance: Instance, min_charge_s: float = 0.0) -> list[str]:
    """All violations of a plan: coverage, double booking, energy/reserve, charger capacity."""
    tt = instance.timetable
    ta = TripArrays.build(instance, planning_energy(instance, plan.safety_margin), plan.arrival_buffer_soc,
                          plan.parked_power_w, plan.parked_rule, plan.parked_rewarm_j)
    problems: list[str] = []
    seen = [tid for b in plan.blocks for tid in b.trip_ids]
    if sorted(seen) != sorted(t.trip_id for t in tt.trips):
        problems.append("trips are not covered exactly once")
    slots = {(s.block_id, s.before_trip_id): s for s in plan.charging}
    for b in plan.blocks:
        idx = [tt.index[t] for t in b.trip_ids]
        dur = []
        for k in range(1, len(idx)):
            s = slots.get((b.block_id, b.trip_ids[k]))
            if s is not None:
                c = connect(instance, ta, np.array([idx[k - 1]]), np.array([idx[k]]), min_charge_s)
                ch = int(c["charger"][0])
                if ch < 0 or instance.chargers[ch].charger_id != s.charger_id:
                    problems.append(f"block {b.block_id}: slot at {s.charger_id} not on its connection")
                elif s.start_s < c["charge_start_s"][0] - 1e-6 or s.end_s > c["charge_end_s"][0] + 1e-6:
                    problems.append(f"block {b.block_id}: slot before {s.before_trip_id} outside its window")
            dur.append(0.0 if s is None else s.end_s - s.start_s)
        ok, _, msgs = simulate_block(instance, ta, idx, dur, min_charge_s)
        problems += [f"block {b.block_id}: {m}" for m in msgs]
    for c in instance.chargers:
        ev = sorted([(s.start_s, 1) for s in plan.charging if s.charger_id == c.charger_id]
                    + [(s.end_s, -1) for s in plan.charging if s.charger_id == c.charger_id])
        level = 0
        for _, d in ev:  # ends sort before starts at equal times, so touching slots do not overlap
            level += d
            if level > c.points:
                problems.append(f"charger {c.charger_id}: more than {c.points} buses at once")
                break
    return problems
