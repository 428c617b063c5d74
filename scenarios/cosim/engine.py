"""The co-simulation time step: observe SUMO, compute the plant and every bus's ECP, record.

SUMO (through :mod:`scenarios.cosim.coupling`) moves the buses in traffic; the plant turns
their motion into the true HV power and the sensor signals the paper's bus gave its ECP; each
bus on a trip feeds its own :class:`ecp.OnlineECP`. Whoever drives the engine (the
evaluation timetable, or a dispatcher through :mod:`scenarios.cosim.executor`) starts trips
with :meth:`Engine.start_trip`, sets charger power, and calls :meth:`Engine.step`.

A bus exists in SUMO only while it drives a trip or a deadhead (:meth:`Engine.start_deadhead`:
an empty bus on the leg's bus path, no stops, no ECP); between them it stands at a place
(laying over or charging) as a plant state only. Its dwell at stops is passenger-driven
(:meth:`scenarios.plant.Plant.at_stop`) and applied to SUMO when the bus stops.
"""
from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import pandas as pd

from ebus.glossary import J_PER_KWH
from ecp import OnlineECP, Projection
from ecp.adaptive import AdaptiveECP
from ecp.errors import InputError
from ecp.fleet import N_ESTIMATE, FleetECP
from scenarios.plant import FleetDistributions, Plant, SumoState, draw_fleet
from scenarios.plant.external import ExternalTruthPlant
from sumo_nets.build import BuiltNetwork, build_network
from sumo_nets.deadheads import DeadheadPath, deadhead_routes_xml
from sumo_nets.lines import line_route

from .coupling import SumoSession, write_bus_vtype
from .setup import EngineSetup
from .traffic import write_background_demand
from .trips import TripLog

#: Step the buses' plain predictors in one compiled call (:class:`ecp.fleet.FleetECP`); False
#: updates each one on its own, the path before it: the same bits, slower (benchmarks and a
#: test compare the two).
BATCHED_ECP = True


@dataclass
class EngineResult:
    """Tables of a finished run (units in column names)."""

    trips: pd.DataFrame
    trace: pd.DataFrame
    stops: pd.DataFrame
    teleports: int
    collisions: int
    samples: dict = field(default_factory=dict)  #: trip_id -> prediction series
    #: live probe data of the lines' edges: time_s, edge_id, speed_mps (NaN: no vehicle), vehicles
    probe: pd.DataFrame = field(default_factory=pd.DataFrame)
    #: one row per deadhead driven in SUMO (:data:`DEADHEAD_COLUMNS`)
    deadheads: pd.DataFrame = field(default_factory=pd.DataFrame)


#: Columns of :attr:`EngineResult.deadheads`.
DEADHEAD_COLUMNS = ("bus_id", "vehicle_id", "from_stop", "to_stop", "departure_s", "arrival_s", "driven_time_s",
                    "distance_m", "energy_battery_true_kwh", "arrived", "teleported")


@dataclass
class DeadheadRun:
    """An empty bus driving a deadhead leg in SUMO (accumulated step by step)."""

    bus: int
    vehicle_id: str
    path: DeadheadPath
    departure_s: float
    distance_m: float = 0.0
    energy_j: float = 0.0
    teleported: bool = False

    def row(self, t: float, bus_id: str, arrived: bool) -> dict:
        return dict(bus_id=bus_id, vehicle_id=self.vehicle_id, from_stop=self.path.src, to_stop=self.path.dest,
                    departure_s=self.departure_s, arrival_s=t, driven_time_s=t - self.departure_s,
                    distance_m=self.distance_m, energy_battery_true_kwh=self.energy_j / J_PER_KWH,
                    arrived=arrived, teleported=self.teleported)


class Engine:
    """One co-simulation run; see the module docstring. Use as a context manager."""

    def __init__(self, setup: EngineSetup) -> None:
        self.setup = setup
        built = setup.built
        setup.work_dir.mkdir(parents=True, exist_ok=True)
        self.lines = {ln.line_id: ln for ln in built.lines}
        self._routes: dict = {}
        dist = setup.fleet or FleetDistributions(ambient_temperature_c=setup.ambient_temperature_c)
        self.buses = draw_fleet(setup.n_buses, setup.seed, dist)
        self.bus_ids = setup.bus_ids or tuple(f"bus_{k:03d}" for k in range(setup.n_buses))
        ox, oy = built.net_offset_m
        self.projection = Projection(built.proj_parameter, offset_x_m=ox, offset_y_m=oy)
        self.plant = Plant(self.buses, self.projection.to_lonlat, sensors=setup.sensors,
                           battery=setup.battery, demand=setup.passengers,
                           initial_soc=setup.initial_soc, braking=setup.braking)
        self.external = setup.plant_model != "testbed"
        if self.external:
            self.plant = ExternalTruthPlant(self.plant, setup.plant_model)
        self.demand = write_background_demand(built.net_file, setup.work_dir / "background.rou.xml",
                                              setup.traffic, begin_s=setup.begin_s,
                                              end_s=setup.end_s, seed=setup.seed)
        vtype = write_bus_vtype(setup.work_dir / "ebus.rou.xml", setup.plant_model,
                                accel_decel_mps2=setup.driver_accel_decel_mps2)
        route_files = [vtype, built.routes_file, self.demand.file]
        self._legs = {(p.src, p.dest): p for p in setup.deadheads}
        if self._legs:
            dh_file = setup.work_dir / "deadheads.rou.xml"
            dh_file.write_text(deadhead_routes_xml(setup.deadheads), encoding="utf-8")
            route_files.insert(2, dh_file)
        self.sumo = SumoSession(built.net_file, [built.stops_file], route_files,
                                step_length_s=setup.step_length_s, begin_s=setup.begin_s,
                                end_s=setup.end_s, seed=setup.seed,
                                log_file=setup.work_dir / "sumo.log", read_electricity=self.external)
        if setup.signals_green:
            self.sumo.hold_signals_green()
        n = setup.n_buses
        first = self.route(next(iter(self.lines)))
        self._xy = np.column_stack([np.full(n, first.x_m[0]), np.full(n, first.y_m[0])])
        # numba loads its compiled kernels on their first call (~0.5 s): pay it here, not in
        # the first step of the run
        OnlineECP(first, setup.ecp_params).update_xy(setup.begin_s, first.x_m[0], first.y_m[0],
                                                      0.0, 600.0, 0.0, 15000.0, True)
        self._trip: list[Optional[TripLog]] = [None] * n
        self._deadhead: list[Optional[DeadheadRun]] = [None] * n
        self._deadhead_rows: list[dict] = []
        self._n_deadheads = 0
        #: the deadheads that ended in the last step (arrived or teleported to their end)
        self.ended_deadheads: list[dict] = []
        self._adaptive: list = [None] * n  # each bus's last adaptive ECP: it learns across trips
        # the plain predictors of the buses on a trip, stepped in one compiled call per step;
        # _slot[bus] is its bus's slot (-1: none, its predictor updates on its own)
        self._fleet_ecp = FleetECP(capacity=max(n, 1))
        self._slot = np.full(n, -1, dtype=np.int64)
        self._bus_of_vehicle: dict[str, int] = {}
        self.charger_power_w = np.zeros(n)
        #: buses parked with their auxiliaries off this step (set by the executor; the plant
        #: then draws the standby load of ``setup.parked`` and lets the cabin drift)
        self.aux_off = np.zeros(n, dtype=bool)
        self._trip_rows: list[dict] = []
        self._samples: dict = {}
        self._trace: list[dict] = []
        self._next_trace = setup.begin_s
        self.teleports = 0
        self.collisions = 0
        self.last_truth = None
        # per trip, the steps it drove in SUMO (as its battery energy): the auxiliaries' energy
        # and the pack's internal losses [J], read when it closes (reset when it starts)
        self._trip_aux_j = np.zeros(n)
        self._trip_loss_j = np.zeros(n)
        self._loss_seen_j = np.zeros(n)
        # probe data: the distinct edges of all lines, polled together
        self.probe_edges = tuple(dict.fromkeys(e for ln in built.lines for e in ln.edges))
        self._probe_rows: list[tuple] = []
        self._next_probe = setup.begin_s

    # ------------------------------------------------------------------ lines
    def route(self, line_id: str):
        """The ECP route of a line (built once, shared by all buses)."""
        if line_id not in self._routes:
            if line_id not in self.lines:
                raise InputError(f"line {line_id!r} not in network {self.setup.built.name!r} "
                                 f"(known: {', '.join(self.lines)})")
            self._routes[line_id] = line_route(self.setup.built, line_id)
        return self._routes[line_id]

    # ------------------------------------------------------------------ control
    @property
    def time_s(self) -> float:
        return self.sumo.time_s

    def on_trip(self, bus: int) -> Optional[TripLog]:
        return self._trip[bus]

    def start_trip(self, bus: int, line_id: str, trip_id: str) -> str:
        """Put bus ``bus`` on a trip of ``line_id`` now; returns its SUMO vehicle id."""
        if self._trip[bus] is not None:
            raise InputError(f"{self.bus_ids[bus]} is already on trip {self._trip[bus].trip_id}")
        route = self.route(line_id)
        line = self.lines[line_id]
        vid = f"{self.bus_ids[bus]}.{trip_id}"
        self.sumo.add_bus(vid, f"line_{line_id}", depart_pos_m=line.depart_pos_m,
                          arrival_pos_m=line.arrival_pos_m)
        if self.setup.ecp_mode == "adaptive":
            ecp = self._next_adaptive(bus, route)
            shadow = None
        else:
            ecp = OnlineECP(route, self.setup.ecp_params)
            shadow = self._next_adaptive(bus, route) if self.setup.shadow_adaptive else None
        self.plant.start_trip(bus, self.time_s)  # the load it leaves the terminal with
        self._trip_aux_j[bus] = self._trip_loss_j[bus] = 0.0
        if self.external:  # SUMO's model computes with the plant's true mass, load included
            self.sumo.set_mass(vid, self.plant.mass_kg[bus])
        self._trip[bus] = TripLog(trip_id, line_id, bus, vid, route, ecp, self.time_s, shadow=shadow,
                                  cabin_at_departure_c=float(self.plant.cabin_temperature_c[bus]))
        if BATCHED_ECP and FleetECP.supports(ecp):
            self._slot[bus] = self._fleet_ecp.attach(ecp)
        self._bus_of_vehicle[vid] = bus
        self._xy[bus] = (route.x_m[0], route.y_m[0])
        return vid

    def start_deadhead(self, bus: int, src: str, dest: str) -> str:
        """Send bus ``bus`` empty from place ``src`` to place ``dest`` now; returns its vehicle id."""
        if self._trip[bus] is not None or self._deadhead[bus] is not None:
            raise InputError(f"{self.bus_ids[bus]} is already driving")
        path = self._legs.get((src, dest))
        if path is None:
            raise InputError(f"no deadhead leg {src!r} -> {dest!r} in this run (places: "
                             f"{', '.join(sorted({a for a, _ in self._legs}))})")
        self._n_deadheads += 1
        vid = f"{self.bus_ids[bus]}.dh{self._n_deadheads}"
        self.sumo.add_bus(vid, path.route_id, depart_pos_m=path.depart_pos_m, arrival_pos_m=path.arrival_pos_m)
        if self.external:
            self.sumo.set_mass(vid, self.plant.mass_kg[bus])
        self._deadhead[bus] = DeadheadRun(bus, vid, path, self.time_s)
        self._bus_of_vehicle[vid] = bus
        return vid

    def on_deadhead(self, bus: int) -> Optional[DeadheadRun]:
        return self._deadhead[bus]

    def abandon_deadhead(self, bus: int) -> Optional[dict]:
        """Take a bus off its deadhead (stranded): its SUMO vehicle is removed, the leg closed."""
        run = self._deadhead[bus]
        if run is None:
            return None
        self.sumo.remove_bus(run.vehicle_id)
        return self._close_deadhead(bus, self.time_s, arrived=False)

    def _close_deadhead(self, bus: int, t: float, *, arrived: bool) -> dict:
        run = self._deadhead[bus]
        row = run.row(t, self.bus_ids[bus], arrived)
        self._deadhead_rows.append(row)
        self._bus_of_vehicle.pop(run.vehicle_id, None)
        self._deadhead[bus] = None
        return row

    def _next_adaptive(self, bus: int, route):
        prev = self._adaptive[bus]
        ecp = prev.next_trip(route) if prev is not None else AdaptiveECP(route, self.setup.ecp_params)
        self._adaptive[bus] = ecp
        return ecp

    def abandon_trip(self, bus: int) -> Optional[dict]:
        """Take a bus off its trip (stranded): its SUMO vehicle is removed, the trip closed."""
        log = self._trip[bus]
        if log is None:
            return None
        self.sumo.remove_bus(log.vehicle_id)
        return self._close(bus, self.time_s)

    # ------------------------------------------------------------------ the step
    def step(self) -> list[dict]:
        """Advance one step; returns the rows of the trips that ended in it."""
        states, ev = self.sumo.step()
        t = self.sumo.time_s
        dt = self.setup.step_length_s
        self.teleports, self.collisions = ev.teleports_total, ev.collisions_total
        n = self.setup.n_buses
        idx = np.fromiter((self._bus_of_vehicle[v] for v in states.vehicle_ids), dtype=np.int64,
                          count=len(states.vehicle_ids))
        speed = np.zeros(n)
        accel = np.zeros(n)
        slope = np.zeros(n)
        at_stop = np.zeros(n, dtype=bool)
        speed[idx] = states.speed_mps
        accel[idx] = states.accel_mps2
        slope[idx] = np.degrees(np.arctan(states.grade))
        at_stop[idx] = states.stopped_at_bus_stop
        self._xy[idx, 0] = states.x_m
        self._xy[idx, 1] = states.y_m
        for vid in ev.teleported:
            b = self._bus_of_vehicle[vid]
            (self._trip[b] if self._trip[b] is not None else self._deadhead[b]).teleported = True
        for vid, stop_id in ev.stop_arrivals:
            b = self._bus_of_vehicle[vid]
            log = self._trip[b]
            final = stop_id == self.lines[log.line_id].stops[-1].stop_id
            log.reached_last_stop |= final
            dwell = self.plant.at_stop(b, stop_id, terminus=final)
            if not final:
                self.sumo.set_current_stop_duration(vid, dwell)
            if self.external:
                self.sumo.set_mass(vid, self.plant.mass_kg[b])
        state = SumoState.unchecked(speed, accel, slope, self._xy[:, 0].copy(), self._xy[:, 1].copy(),
                                    at_stop, at_stop)
        if self.external:
            p_ext = np.zeros(n)
            p_ext[idx] = states.electric_power_w
            sig, truth = self.plant.step(dt, state, self.charger_power_w, self.aux_off,
                                         self.setup.parked.standby_w, traction_power_w=p_ext)
        else:
            sig, truth = self.plant.step(dt, state, self.charger_power_w, self.aux_off,
                                         self.setup.parked.standby_w)
        self.last_truth = truth
        traction_j = truth.traction_power_w * dt
        battery_j = truth.step_energy_j
        self._trip_aux_j[idx] += truth.aux_power_w[idx] * dt
        self._trip_loss_j[idx] += truth.battery_loss_j[idx] - self._loss_seen_j[idx]
        self._loss_seen_j[:] = truth.battery_loss_j
        signals = [a[idx] for a in (sig.gps_lon_deg, sig.gps_lat_deg, sig.speed_mps,
                                     sig.hv_voltage_v, sig.hv_current_a, sig.ecas_weight_kg,
                                     sig.standstill, sig.kneeling, sig.accelerator_pressed)]
        slots = self._slot[idx]
        in_fleet = slots >= 0
        if in_fleet.any():  # every plain predictor in one call, as each one's own update
            self._fleet_ecp.update(slots[in_fleet], t, *(a[in_fleet] for a in signals))
        out = np.zeros((len(idx), N_ESTIMATE))
        out[in_fleet] = self._fleet_ecp.estimates(slots[in_fleet])
        # the buses on a trip, as plain floats once: numpy scalar indexing per bus and signal
        # cost more than the update itself
        cols = [a.tolist() for a in signals] + [traction_j[idx].tolist(), battery_j[idx].tolist()]
        dist_true = states.odometer_m.astype(float)
        trips = self._trip
        for b, d, fleet, row, lon, lat, v, u, i, m, still, kneel, pedal, e_trac, e_bat in zip(
                idx.tolist(), dist_true.tolist(), in_fleet.tolist(), out.tolist(), *cols):
            log = trips[b]
            if log is None:  # an empty bus on a deadhead: no ECP; its energy is booked below
                self._deadhead[b].distance_m = d
                continue
            if fleet:  # updated above: its outputs are ``row``
                log.add_values(t, d, row, e_trac, e_bat)
            else:
                log.add(t, d, log.ecp.update(t, lon, lat, v, u, i, m, still, kneel, pedal), e_trac,
                        e_bat)
            if log.shadow is not None:
                log.add_shadow(log.shadow.update(t, lon, lat, v, u, i, m, still, kneel, pedal))
        if self.setup.probe_every_s > 0 and t >= self._next_probe:
            v_mps, count = self.sumo.edge_mean_speeds(self.probe_edges)
            self._probe_rows.append((t, v_mps, count))
            self._next_probe = t + self.setup.probe_every_s
        if self._legs:  # only where a run has deadheads: nothing added to the per-step path otherwise
            for run in self._deadhead:
                if run is not None:  # from the command on, waiting to pull out included (as the ledger books it)
                    run.energy_j += float(battery_j[run.bus])
        if self.setup.trace_every_s > 0 and t >= self._next_trace and len(idx):
            on_trip = np.fromiter((trips[b] is not None for b in idx.tolist()), dtype=bool, count=len(idx))
            if on_trip.all():
                self._record(t, idx, states, dist_true, truth)
            elif on_trip.any():
                self._record(t, idx[on_trip], states.subset(on_trip), dist_true[on_trip], truth)
            self._next_trace = t + self.setup.trace_every_s
        ended = []
        self.ended_deadheads = []
        for vid in ev.arrived:
            b = self._bus_of_vehicle[vid]
            if self._deadhead[b] is not None:
                self.ended_deadheads.append(self._close_deadhead(b, t, arrived=True))
            else:
                ended.append(self._close(b, t))
        return ended

    def _close(self, bus: int, t: float) -> dict:
        log = self._trip[bus]
        row = log.row(t, traffic=self.setup.traffic, seed=self.setup.seed, bus_id=self.bus_ids[bus])
        row["plant_model"] = self.setup.plant_model
        row["energy_aux_true_kwh"] = float(self._trip_aux_j[bus]) / J_PER_KWH
        row["energy_battery_loss_true_kwh"] = float(self._trip_loss_j[bus]) / J_PER_KWH
        self._trip_rows.append(row)
        self._samples[log.trip_id] = log.samples()
        self._bus_of_vehicle.pop(log.vehicle_id, None)
        self._trip[bus] = None
        if self._slot[bus] >= 0:
            self._fleet_ecp.detach(int(self._slot[bus]))
            self._slot[bus] = -1
        return row

    def _record(self, t, idx, states, dist_true, truth) -> None:
        ests = [self._trip[b].ecp.last for b in idx]
        self._trace.append(dict(
            time_s=np.full(len(idx), t), bus_id=np.array([self.bus_ids[b] for b in idx]),
            trip_id=np.array([self._trip[b].trip_id for b in idx]),
            line_id=np.array([self._trip[b].line_id for b in idx]),
            x_m=states.x_m, y_m=states.y_m, speed_mps=states.speed_mps,
            accel_mps2=states.accel_mps2, grade=states.grade, distance_true_m=dist_true,
            distance_ecp_m=np.array([e.distance_m for e in ests]),
            offset_m=np.array([e.offset_m for e in ests]),
            mass_ecp_kg=np.array([e.mass_kg for e in ests]), mass_true_kg=truth.mass_kg[idx],
            energy_consumed_j=np.array([e.energy_consumed_j for e in ests]),
            energy_remaining_j=np.array([e.energy_remaining_j for e in ests]),
            energy_trip_j=np.array([e.energy_trip_j for e in ests]),
            time_remaining_s=np.array([e.time_remaining_s for e in ests]),
            ecp_flag_bits=np.array([e.flag_bits for e in ests], dtype=np.int64),
            soc=truth.soc[idx], hv_power_true_w=truth.hv_power_w[idx],
            traction_power_true_w=truth.traction_power_w[idx]))
        if self.setup.shadow_adaptive:
            sh = [self._trip[b].shadow.last for b in idx]
            self._trace[-1].update(
                energy_trip_adaptive_j=np.array([e.energy_trip_j for e in sh]),
                time_remaining_adaptive_s=np.array([e.time_remaining_s for e in sh]))

    # ------------------------------------------------------------------ results
    def result(self) -> EngineResult:
        trace = (pd.DataFrame({k: np.concatenate([r[k] for r in self._trace]) for k in self._trace[0]})
                 if self._trace else pd.DataFrame())
        probe = pd.DataFrame({
            "time_s": np.repeat([r[0] for r in self._probe_rows], len(self.probe_edges)),
            "edge_id": np.tile(np.array(self.probe_edges, dtype=object), len(self._probe_rows)),
            "speed_mps": np.concatenate([r[1] for r in self._probe_rows]) if self._probe_rows else [],
            "vehicles": np.concatenate([r[2] for r in self._probe_rows]) if self._probe_rows else []})
        return EngineResult(pd.DataFrame(self._trip_rows), trace, self.plant.stop_log(),
                            self.teleports, self.collisions, dict(self._samples), probe,
                            pd.DataFrame(self._deadhead_rows, columns=list(DEADHEAD_COLUMNS)))

    @property
    def last_probe(self) -> Optional[tuple]:
        """The latest poll of the probe edges: (time_s, speed_mps, vehicles), or None."""
        return self._probe_rows[-1] if self._probe_rows else None

    def samples(self, trip_id: str) -> dict:
        """The per-step series of a finished trip (see :meth:`TripLog.samples`)."""
        return self._samples[trip_id]

    def close(self) -> None:
        self.sumo.close()

    def __enter__(self) -> "Engine":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@lru_cache(maxsize=64)
def line_route_cached(network: str, line_id: str):
    """The ECP route of a line of a built-in network (for reports; built once per process)."""
    return line_route(build_network(network), line_id)
