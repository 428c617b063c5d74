"""The one module that talks to SUMO (libsumo). It owns the simulation clock.

Everything it hands on is in SI units and plain numpy arrays: positions in the net's
projected x/y [m], speeds [m/s], accelerations [m/s^2], slopes as grades [-] (SUMO reports
degrees), distances along lanes [m]. Every libsumo error becomes a :class:`SumoError` with a
one-line message, and nothing else in the project imports libsumo.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ecp.errors import InputError
from scenarios.plant.external import (EXTERNAL_MODELS, PLANT_MODELS, BusPowertrain,
                                      power_loss_map, sumo_rate_to_power_w)

try:
    import sumo as _sumo_pkg
    _SUMO_HOME = Path(_sumo_pkg.SUMO_HOME)
except ImportError:  # pragma: no cover - eclipse-sumo is a hard dependency
    _SUMO_HOME = Path(os.environ.get("SUMO_HOME", ""))

# SUMO's C++ core looks up proj.db through these at start-up.
os.environ.setdefault("PROJ_DATA", str(_SUMO_HOME / "data" / "proj"))
os.environ.setdefault("PROJ_LIB", str(_SUMO_HOME / "data" / "proj"))

import libsumo  # noqa: E402

_VARS = (libsumo.VAR_SPEED, libsumo.VAR_ACCELERATION, libsumo.VAR_POSITION, libsumo.VAR_SLOPE,
         libsumo.VAR_STOPSTATE, libsumo.VAR_DISTANCE)
_SPEED, _ACCEL, _POSITION, _SLOPE, _STOPSTATE, _DISTANCE = _VARS
_ELECTRICITY = libsumo.VAR_ELECTRICITYCONSUMPTION  #: read only when a SUMO model is the truth
_STOPPED, _AT_BUS_STOP = 1, 16  # bits of VAR_STOPSTATE
_INVALID = libsumo.INVALID_DOUBLE_VALUE

#: The 12 m battery-electric city bus as SUMO drives it. accel/decel are the comfortable limits
#: of a city bus with standing passengers (about 1.0 and 1.3 m/s^2); sigma adds the driver's
#: imperfection; maxSpeed 80 km/h.
BUS_VTYPE = ('<vType id="ebus" vClass="bus" length="12.00" width="2.55" minGap="2.50" '
             'accel="1.0" decel="1.3" emergencyDecel="5.0" maxSpeed="22.22" sigma="0.3" '
             'tau="1.2" carFollowModel="EIDM" speedFactor="1.0" speedDev="0.05" guiShape="bus"/>')


class SumoError(InputError):
    """SUMO refused an input or failed while running: one line, naming what failed."""


@dataclass(frozen=True)
class BusStates:
    """State of the tracked buses after a step, arrays (n,) in the order of ``vehicle_ids``."""

    vehicle_ids: tuple[str, ...]
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    grade: np.ndarray
    stopped_at_bus_stop: np.ndarray
    odometer_m: np.ndarray  #: distance driven since insertion (SUMO's own, over junctions too)
    #: power of SUMO's electric model at the inverter DC link [W] (NaN: the model's state was
    #: invalid); None unless the session reads it (``read_electricity``)
    electric_power_w: Optional[np.ndarray] = None

    def subset(self, keep: np.ndarray) -> "BusStates":
        """The states of the buses where the boolean mask ``keep`` (n,) is True."""
        ids = tuple(v for v, k in zip(self.vehicle_ids, keep) if k)
        pw = None if self.electric_power_w is None else self.electric_power_w[keep]
        return BusStates(ids, self.speed_mps[keep], self.accel_mps2[keep], self.x_m[keep], self.y_m[keep],
                         self.grade[keep], self.stopped_at_bus_stop[keep], self.odometer_m[keep], pw)


@dataclass(frozen=True)
class StepEvents:
    """What happened to the tracked buses and the traffic in the last step."""

    arrived: tuple[str, ...]         #: tracked buses that left the simulation (route end or removal)
    teleported: tuple[str, ...]      #: tracked buses that started a teleport
    stop_arrivals: tuple[tuple[str, str], ...]  #: (vehicle, busStop id) of buses that just stopped
    teleports_total: int             #: all vehicles, since the start
    collisions_total: int            #: all vehicles, since the start


def sumo_binary(name: str = "sumo") -> Path:
    """Path of a SUMO binary (sumo, netconvert, duarouter) from the eclipse-sumo wheel."""
    path = _SUMO_HOME / "bin" / name
    if not path.exists():
        raise SumoError(f"SUMO binary {name!r} not found under {_SUMO_HOME / 'bin'}")
    return path


class SumoSession:
    """One running SUMO simulation (libsumo: one per process).

    Parameters
    ----------
    net_file, additional_files, route_files : SUMO inputs.
    step_length_s : simulation step [s].
    begin_s, end_s : simulated period [s after midnight].
    seed : SUMO's random seed (driver imperfection, insertion).
    log_file : where SUMO's warnings go (kept out of the console).
    read_electricity : also read the tracked buses' electricity consumption every step (when
        one of SUMO's electric models is the truth): ``BusStates.electric_power_w``.
    """

    def __init__(self, net_file, additional_files: Sequence, route_files: Sequence, *,
                 step_length_s: float, begin_s: float, end_s: float, seed: int,
                 log_file=None, read_electricity: bool = False) -> None:
        for f in [net_file, *additional_files, *route_files]:
            if not Path(f).is_file():
                raise SumoError(f"{f}: SUMO input file not found")
        args = [str(sumo_binary()), "-n", str(net_file),
                "--step-length", repr(float(step_length_s)),
                "--begin", repr(float(begin_s)), "--end", repr(float(end_s)),
                "--seed", str(int(seed)), "--no-step-log", "true",
                "--time-to-teleport", "300", "--collision.action", "warn",
                "--ignore-route-errors", "true", "--duration-log.disable", "true"]
        if additional_files:
            args += ["-a", ",".join(map(str, additional_files))]
        if route_files:
            args += ["-r", ",".join(map(str, route_files))]
        # warnings (teleports and the like) would flood the console: they are counted through
        # the API instead; the log keeps SUMO's own messages
        args += ["--no-warnings", "true"]
        if log_file is not None:
            args += ["--log", str(log_file)]
        _check_inputs(args, begin_s)
        self.step_length_s = float(step_length_s)
        self._vars = _VARS + ((_ELECTRICITY,) if read_electricity else ())
        self._tracked: list[str] = []
        self._tracked_set: set[str] = set()
        self._stopped: dict[str, bool] = {}
        #: tracked buses SUMO has not inserted yet: subscribed once inserted, since SUMO computes
        #: a subscription every step, inserted or not (at 200 requested buses, 160 waiting,
        #: that was half again SUMO's own step; docs/perf.md 3f)
        self._waiting: set[str] = set()
        self._teleports = 0
        self._collisions = 0
        #: wall time spent inside SUMO's own step so far [s] (for overhead benchmarks)
        self.sumo_wall_s = 0.0
        try:
            libsumo.start(args)
        except libsumo.TraCIException as exc:
            raise SumoError(f"SUMO failed to start on {net_file}: {_first_line(exc)}") from None
        self.open = True

    # ---------------------------------------------------------------- clock
    @property
    def time_s(self) -> float:
        return float(libsumo.simulation.getTime())

    def step(self) -> tuple[BusStates, StepEvents]:
        """Advance one step; return the tracked buses' states and the step's events."""
        try:
            t0 = time.perf_counter()
            libsumo.simulationStep()
            self.sumo_wall_s += time.perf_counter() - t0
            self._subscribe_inserted()
            results = libsumo.vehicle.getAllSubscriptionResults()
            arrived_all = libsumo.simulation.getArrivedIDList()
            teleported_all = libsumo.simulation.getStartingTeleportIDList()
            self._teleports += libsumo.simulation.getStartingTeleportNumber()
            self._collisions += libsumo.simulation.getCollidingVehiclesNumber()
        except libsumo.TraCIException as exc:
            raise SumoError(f"SUMO failed at t={self.time_s:.1f} s: {_first_line(exc)}") from None
        arrived = tuple(v for v in arrived_all if v in self._tracked_set)
        for v in arrived:
            self._untrack(v)
        teleported = tuple(v for v in teleported_all if v in self._tracked_set)
        # a bus added but not yet inserted (lane full) reports invalid values: not there yet
        ids = tuple(v for v in self._tracked
                    if v in results and results[v][libsumo.VAR_SPEED] != _INVALID)
        rows = [results[v] for v in ids]
        speed = np.array([r[_SPEED] for r in rows], dtype=float)
        accel = np.array([r[_ACCEL] for r in rows], dtype=float)
        xy = np.array([r[_POSITION] for r in rows], dtype=float).reshape(-1, 2)
        slope = np.array([r[_SLOPE] for r in rows], dtype=float)
        odo = np.array([r[_DISTANCE] for r in rows], dtype=float)
        stop_state = np.array([r[_STOPSTATE] for r in rows], dtype=np.int64)
        at_stop = ((stop_state & _STOPPED) != 0) & ((stop_state & _AT_BUS_STOP) != 0)
        stopped = self._stopped
        arrivals = [(ids[k], self._current_stop(ids[k])) for k in np.flatnonzero(at_stop).tolist()
                    if not stopped[ids[k]]]
        stopped.update(zip(ids, at_stop.tolist()))
        elec = (sumo_rate_to_power_w([r[_ELECTRICITY] for r in rows])
                if len(self._vars) > len(_VARS) else None)
        states = BusStates(ids, np.maximum(speed, 0.0), accel, xy[:, 0].copy(), xy[:, 1].copy(),
                           np.tan(np.radians(slope)), at_stop, odo, elec)
        events = StepEvents(arrived, teleported, tuple(arrivals), self._teleports, self._collisions)
        return states, events

    def step_only(self) -> None:
        """Advance one step and read nothing back (bare SUMO, for baselines; a bus added
        tracked is still subscribed once inserted, as in :meth:`step`)."""
        try:
            t0 = time.perf_counter()
            libsumo.simulationStep()
            self.sumo_wall_s += time.perf_counter() - t0
            self._subscribe_inserted()
        except libsumo.TraCIException as exc:
            raise SumoError(f"SUMO failed at t={self.time_s:.1f} s: {_first_line(exc)}") from None

    def _subscribe_inserted(self) -> None:
        """Subscribe the tracked buses SUMO inserted in this step (subscribing returns the
        step's values at once, so none of their steps is missed)."""
        if self._waiting:
            for v in libsumo.simulation.getDepartedIDList():
                if v in self._waiting:
                    libsumo.vehicle.subscribe(v, self._vars)
                    self._waiting.discard(v)

    # ---------------------------------------------------------------- buses
    def add_bus(self, vehicle_id: str, route_id: str, *, depart_pos_m: float,
                arrival_pos_m: float, type_id: str = "ebus", track: bool = True) -> None:
        """Insert a bus now on a route defined in the route files, and track it (``track``
        False: SUMO drives it and nothing is read back, as for a baseline run)."""
        try:
            libsumo.vehicle.add(vehicle_id, route_id, typeID=type_id, depart="now",
                                departLane="best", departPos=repr(float(depart_pos_m)),
                                departSpeed="0", arrivalPos=repr(float(arrival_pos_m)))
        except libsumo.TraCIException as exc:
            raise SumoError(f"SUMO refused bus {vehicle_id!r} on route {route_id!r}: "
                            f"{_first_line(exc)}") from None
        if not track:
            return
        self._waiting.add(vehicle_id)  # subscribed when SUMO inserts it (step)
        self._tracked.append(vehicle_id)
        self._tracked_set.add(vehicle_id)
        self._stopped[vehicle_id] = False

    def set_current_stop_duration(self, vehicle_id: str, duration_s: float) -> None:
        """Set how long the bus dwells at the stop where it stands now [s]."""
        try:
            libsumo.vehicle.setStopParameter(vehicle_id, 0, "duration", repr(float(duration_s)))
        except libsumo.TraCIException as exc:
            raise SumoError(f"SUMO refused a dwell of {duration_s} s for {vehicle_id!r}: "
                            f"{_first_line(exc)}") from None

    def set_mass(self, vehicle_id: str, mass_kg: float) -> None:
        """Set a bus's mass [kg] (SUMO's electric models compute with it)."""
        try:
            libsumo.vehicle.setMass(vehicle_id, float(mass_kg))
        except libsumo.TraCIException as exc:
            raise SumoError(f"SUMO refused mass {mass_kg} kg for {vehicle_id!r}: "
                            f"{_first_line(exc)}") from None

    def remove_bus(self, vehicle_id: str) -> None:
        """Take a bus out of the simulation (e.g. stranded)."""
        if vehicle_id in self._tracked_set:
            try:
                # unsubscribe first: a subscription outlives its vehicle, and the next step fails
                # with "Vehicle ... is not known" (a bus still waiting to be inserted has none)
                if vehicle_id not in self._waiting:
                    libsumo.vehicle.unsubscribe(vehicle_id)
                libsumo.vehicle.remove(vehicle_id)
            except libsumo.TraCIException:
                pass  # already gone
            self._untrack(vehicle_id)

    def remove_untracked(self, vehicle_id: str) -> None:
        """Take out a bus added with ``track=False`` (a baseline run replaying a day's strandings)."""
        try:
            libsumo.vehicle.remove(vehicle_id)
        except libsumo.TraCIException as exc:
            raise SumoError(f"SUMO could not remove {vehicle_id!r}: {_first_line(exc)}") from None

    def _current_stop(self, vehicle_id: str) -> str:
        stops = libsumo.vehicle.getStops(vehicle_id, 1)
        return stops[0].stoppingPlaceID if stops else ""

    def _untrack(self, vehicle_id: str) -> None:
        self._tracked.remove(vehicle_id)
        self._tracked_set.discard(vehicle_id)
        self._waiting.discard(vehicle_id)
        self._stopped.pop(vehicle_id, None)

    # ---------------------------------------------------------------- traffic
    def mean_speed_mps(self) -> float:
        """Mean speed of all vehicles in the network now [m/s] (NaN when empty)."""
        ids = libsumo.vehicle.getIDList()
        if not ids:
            return float("nan")
        return float(np.mean([libsumo.vehicle.getSpeed(v) for v in ids]))

    def edge_mean_speeds(self, edge_ids: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        r"""Probe data of the last step: vehicle-weighted mean speed and vehicle count per edge.

        Parameters
        ----------
        edge_ids : edge ids (repeats allowed, e.g. a line's route edges).

        Returns
        -------
        speed_mps : (n,) mean speed of the vehicles on each edge [m/s]; NaN where none is.
        vehicles : (n,) number of vehicles on each edge (int).

        Notes
        -----
        Built from the lanes (``lane.getLastStepMeanSpeed`` and ``getLastStepVehicleNumber``):

        .. math:: \bar v_e = \sum_{l \in e} n_l \bar v_l \Big/ \sum_{l \in e} n_l

        not from ``edge.getLastStepMeanSpeed``: SUMO 1.28 returns the lane speed limit for an
        empty edge and, on a partly occupied multi-lane edge, counts every empty lane as one
        vehicle at the speed limit (one car at 11.1 m/s beside an empty 13.9 m/s lane reads
        12.5 m/s), which biases the probe speed towards free flow. Empty edges come back as
        NaN with count 0 so that no one mistakes the limit for a measurement. Buses on the
        edge count like any vehicle (a bus standing at a stop reads 0 m/s). It costs two
        calls per lane (about 0.2 ms for the 482 lanes of the three Adlershof lines): poll it
        every 30-60 s, not every step.
        """
        key = tuple(edge_ids)
        cache = self.__dict__.setdefault("_edge_lanes", {})  # edge list -> (lane ids, owner)
        lanes = cache.get(key)
        if lanes is None:
            lane_ids, owner = [], []
            for k, e in enumerate(key):
                try:
                    n = libsumo.edge.getLaneNumber(e)
                except libsumo.TraCIException as exc:
                    raise SumoError(f"edge_mean_speeds: edge {e!r}: {_first_line(exc)}") from None
                lane_ids += [f"{e}_{i}" for i in range(n)]
                owner += [k] * n
            lanes = (lane_ids, np.asarray(owner, dtype=np.intp))
            cache[key] = lanes
        lane_ids, owner = lanes
        try:
            n_l = np.array([libsumo.lane.getLastStepVehicleNumber(ln) for ln in lane_ids], float)
            v_l = np.array([libsumo.lane.getLastStepMeanSpeed(ln) for ln in lane_ids], float)
        except libsumo.TraCIException as exc:
            raise SumoError(f"edge_mean_speeds at t={self.time_s:.1f} s: {_first_line(exc)}") from None
        count = np.bincount(owner, weights=n_l, minlength=len(key))
        moving = np.bincount(owner, weights=n_l * v_l, minlength=len(key))
        with np.errstate(invalid="ignore", divide="ignore"):
            speed = np.where(count > 0, moving / count, np.nan)
        return speed, count.astype(np.int64)

    def hold_signals_green(self) -> None:
        """Switch every traffic light to all-green for the rest of the run (an ablation)."""
        for tls in libsumo.trafficlight.getIDList():
            state = libsumo.trafficlight.getRedYellowGreenState(tls)
            libsumo.trafficlight.setRedYellowGreenState(tls, "G" * len(state))

    def vehicle_count(self) -> int:
        return int(libsumo.vehicle.getIDCount())

    def pending(self) -> int:
        """Vehicles still to come (loaded or running): 0 when the demand is exhausted."""
        return int(libsumo.simulation.getMinExpectedNumber())

    def close(self) -> None:
        if self.open:
            try:
                libsumo.close()
            finally:
                self.open = False

    def __enter__(self) -> "SumoSession":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: digests of input sets a subprocess has loaded without error in this process
_CHECKED: set[tuple] = set()
_FILE_FLAGS = ("-n", "-a", "-r")


def _inputs_digest(args: list) -> tuple:
    """What the probe's verdict depends on: the options and the contents of the input files
    (the modes of a run write identical route files to different directories)."""
    key = []
    for flag, value in zip(args, args[1:] + [None]):
        if flag in _FILE_FLAGS:
            for f in str(value).split(","):
                key.append((flag, hashlib.sha1(Path(f).read_bytes()).hexdigest()))
        elif flag.startswith("--") and flag != "--log":
            key.append((flag, value))
    return tuple(key)


def _check_inputs(args: list, begin_s: float) -> None:
    """Load the inputs once in a ``sumo`` subprocess: libsumo crashes the whole process on
    some broken inputs (a truncated net segfaults it), a subprocess reports them. Inputs
    with the same contents are probed once per process (saves ~1 s per further mode)."""
    probe = list(args)
    probe[probe.index("--end") + 1] = repr(float(begin_s))
    key = _inputs_digest(probe)
    if key in _CHECKED:
        return
    try:
        done = subprocess.run(probe, capture_output=True, text=True, timeout=600)
    except subprocess.TimeoutExpired:
        raise SumoError("SUMO took over 600 s just to load its inputs") from None
    if done.returncode != 0:
        lines = [ln for ln in (done.stderr + done.stdout).splitlines() if "rror" in ln]
        if lines:
            first = lines[0].strip()
        elif done.returncode < 0:
            first = f"SUMO crashed (signal {-done.returncode}): not a valid SUMO input?"
        else:
            first = f"exit code {done.returncode}"
        raise SumoError(f"SUMO cannot load {args[args.index('-n') + 1]}: {first}")
    _CHECKED.add(key)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def write_bus_vtype(path, model: str = "testbed", powertrain: BusPowertrain = BusPowertrain(),
                    accel_decel_mps2=None) -> Path:
    """Write the bus vType as a SUMO route file (loaded before the line routes).

    ``model`` (``[plant] model``): ``"testbed"`` writes the plain bus; ``"mmpevem"`` and
    ``"sumo_energy"`` add SUMO's electric model with the bus's parameters
    (:func:`bus_vtype_xml`). ``accel_decel_mps2`` = (accel, decel) replaces the vType's own
    (the driver ablation).
    """
    p = Path(path)
    vtype = bus_vtype_xml(model, powertrain)
    if accel_decel_mps2 is not None:
        vtype = vtype.replace('accel="1.0" decel="1.3"', 'accel="%g" decel="%g"' % tuple(accel_decel_mps2))
    p.write_text(f'<?xml version="1.0" encoding="UTF-8"?>\n<routes>\n    {vtype}\n</routes>\n')
    return p


def bus_vtype_xml(model: str = "testbed", pt: BusPowertrain = BusPowertrain()) -> str:
    """The bus vType element, with SUMO's electric model ``model`` on it (parameter names of
    SUMO 1.28: sumo.dlr.de/docs/Models/MMPEVEM.html and Models/Electric.html)."""
    if model not in PLANT_MODELS:
        raise SumoError(f"plant model {model!r}: unknown; known models are {', '.join(PLANT_MODELS)}")
    if model not in EXTERNAL_MODELS:
        return BUS_VTYPE
    params = {"has.battery.device": "true",
              # SUMO's battery device only tracks a charge here; it must never run empty
              "device.battery.capacity": "1e9", "device.battery.chargeLevel": "1e9",
              "constantPowerIntake": "0",  # the plant adds its own auxiliary power
              "rollDragCoefficient": pt.roll_drag, "airDragCoefficient": pt.air_drag,
              "frontSurfaceArea": pt.front_area_m2, "radialDragCoefficient": 0}
    if model == "mmpevem":
        emission = "MMPEVEM"
        params.update(wheelRadius=pt.wheel_radius_m, internalMomentOfInertia=pt.rotating_inertia_kgm2,
                      gearRatio=pt.gear_ratio, gearEfficiency=pt.gear_efficiency,
                      maximumTorque=pt.max_torque_nm, maximumPower=pt.max_power_w,
                      maximumRecuperationTorque=pt.max_regen_torque_nm,
                      maximumRecuperationPower=pt.max_regen_power_w,
                      # 0 divides by zero (NaN); the testbed's battery adds the real R I^2
                      internalBatteryResistance=1e-4, nominalBatteryVoltage=650,
                      powerLossMap=_power_loss_map_text(pt))
    else:
        emission = "Energy/unknown"
        params.update(rotatingMass=pt.rotating_mass_kg,
                      propulsionEfficiency=pt.propulsion_efficiency,
                      recuperationEfficiency=pt.recuperation_efficiency)
    body = "".join(f'<param key="{k}" value="{v:.10g}"/>' if not isinstance(v, str)
                   else f'<param key="{k}" value="{v}"/>' for k, v in params.items())
    head = BUS_VTYPE[:-2] + f' emissionClass="{emission}" mass="{pt.mass_kg:g}">'
    return head + body + "</vType>"


def _power_loss_map_text(pt: BusPowertrain) -> str:
    """SUMO's ``powerLossMap`` value: ``2,1|speeds;torques|losses`` (2 inputs, 1 output; the
    losses torque-major, speed fastest, as in SUMO's own maps, e.g. data/emissions/MMPEVEM)."""
    speed, torque, loss = power_loss_map(pt)
    fmt = lambda a: ",".join(f"{x:.6g}" for x in np.ravel(a))  # noqa: E731
    return f"2,1|{fmt(speed)};{fmt(torque)}|{fmt(loss)}"


def run_summary(net_file, route_files: Sequence, *, begin_s: float, end_s: float, seed: int,
                work_dir, period_s: float = 60.0, extra_args: Sequence[str] = ()) -> dict:
    """Run the ``sumo`` binary (not libsumo: it may run beside a libsumo session) and return
    its summary output: arrays ``time_s``, ``inserted``, ``running``, ``arrived``,
    ``teleports``, ``mean_speed_mps`` (network-wide, every ``period_s``; counts cumulative
    except ``running``)."""
    import xml.etree.ElementTree as ET

    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    summary = work / "summary.xml"
    args = [str(sumo_binary()), "-n", str(net_file), "-r", ",".join(map(str, route_files)),
            "--begin", repr(float(begin_s)), "--end", repr(float(end_s)), "--seed", str(int(seed)),
            "--summary-output", str(summary), "--summary-output.period", str(int(period_s)),
            "--no-step-log", "true", "--no-warnings", "true", "--duration-log.disable", "true",
            "--ignore-route-errors", "true", "--log", str(work / "sumo.log"), *extra_args]
    try:
        done = subprocess.run(args, capture_output=True, text=True, timeout=3600)
    except subprocess.TimeoutExpired:
        raise SumoError(f"SUMO ran over an hour on {net_file}") from None
    if done.returncode != 0:
        lines = [ln for ln in (done.stderr + done.stdout).splitlines() if "rror" in ln]
        raise SumoError(f"SUMO failed on {net_file}: {lines[0].strip() if lines else done.returncode}")
    steps = ET.parse(summary).getroot().findall("step")
    col = lambda key: np.array([float(s.get(key)) for s in steps])  # noqa: E731
    return dict(time_s=col("time"), inserted=col("inserted"), running=col("running"),
                arrived=col("arrived"), teleports=col("teleports"),
                mean_speed_mps=col("meanSpeed"))
