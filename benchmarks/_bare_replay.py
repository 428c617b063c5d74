"""Bare SUMO driving the same day as a co-simulation: the baseline of the overhead benchmarks.

:func:`recording` notes, for each :class:`~scenarios.cosim.coupling.SumoSession` opened inside
it, the session's inputs and what the engine did to SUMO: every bus added (when, on which
route), every passenger dwell set at a stop, every bus taken out (stranded).
:func:`replay_bare` then drives a new session on the same inputs with nothing read back,
applying the same calls at the same simulated seconds. SUMO is deterministic on the same
inputs, so bare SUMO carries the same vehicles as the co-simulation, step for step
(``steps_with_other_vehicle_count`` shows it where the vehicles were counted). Before 25 Dec
2026 the baselines inserted the buses only, so they dwelled the route file's stop durations
(``replay_dwells=False``): the full day then had 23.0 vehicles in bare SUMO against 29.5 in
the co-simulation, and the ratio compared two different days.

Used by ``full_day.py`` and ``cosim_overhead.py`` (a private module: ``benchmarks/`` is not a
package; both scripts put the checkout on ``sys.path``).
"""
from __future__ import annotations

import contextlib
import dataclasses
import time
from pathlib import Path
from typing import Optional

from scenarios.cosim.coupling import SumoError, SumoSession


@dataclasses.dataclass(frozen=True)
class SessionRecord:
    """One SUMO session as the co-simulation opened it, and the calls that shaped its day."""
    args: tuple
    kwargs: dict
    #: (simulated time [s], vehicle id, route id, depart position [m], arrival position [m], type)
    buses: list = dataclasses.field(default_factory=list)
    #: vehicles in SUMO after each step (only with ``count_vehicles``)
    vehicles: list = dataclasses.field(default_factory=list)
    #: (simulated time [s], vehicle id, dwell [s]): each passenger dwell the engine set
    dwells: list = dataclasses.field(default_factory=list)
    #: (simulated time [s], vehicle id): each bus the engine took out (stranded)
    removals: list = dataclasses.field(default_factory=list)


@contextlib.contextmanager
def recording(record: list, *, count_vehicles: bool = True):
    """Append a :class:`SessionRecord` to ``record`` for each SUMO session opened inside.

    ``count_vehicles`` also reads SUMO's vehicle count after each step (one libsumo call a
    step: leave it out where the co-simulation's own time is measured to the microsecond)."""
    init, add_bus, step = SumoSession.__init__, SumoSession.add_bus, SumoSession.step
    set_dwell, remove = SumoSession.set_current_stop_duration, SumoSession.remove_bus

    def rec_of(session) -> Optional[SessionRecord]:
        return getattr(session, "_benchmark_record", None)

    def recording_init(session, *args, **kwargs):
        init(session, *args, **kwargs)
        session._benchmark_record = SessionRecord(args, dict(kwargs))
        record.append(session._benchmark_record)

    def recording_add_bus(session, vehicle_id, route_id, *, depart_pos_m, arrival_pos_m, type_id="ebus",
                          track=True):
        add_bus(session, vehicle_id, route_id, depart_pos_m=depart_pos_m, arrival_pos_m=arrival_pos_m,
                type_id=type_id, track=track)
        if (rec := rec_of(session)) is not None:
            rec.buses.append((session.time_s, vehicle_id, route_id, depart_pos_m, arrival_pos_m, type_id))

    def counting_step(session):
        out = step(session)
        if count_vehicles and (rec := rec_of(session)) is not None:
            rec.vehicles.append(session.vehicle_count())
        return out

    def recording_dwell(session, vehicle_id, duration_s):
        set_dwell(session, vehicle_id, duration_s)
        if (rec := rec_of(session)) is not None:
            rec.dwells.append((session.time_s, vehicle_id, float(duration_s)))

    def recording_remove(session, vehicle_id):
        remove(session, vehicle_id)
        if (rec := rec_of(session)) is not None:
            rec.removals.append((session.time_s, vehicle_id))

    SumoSession.__init__, SumoSession.add_bus, SumoSession.step = recording_init, recording_add_bus, counting_step
    SumoSession.set_current_stop_duration, SumoSession.remove_bus = recording_dwell, recording_remove
    try:
        yield record
    finally:
        SumoSession.__init__, SumoSession.add_bus, SumoSession.step = init, add_bus, step
        SumoSession.set_current_stop_duration, SumoSession.remove_bus = set_dwell, remove


def replay_bare(rec: SessionRecord, end_s: float, *, log_file: Optional[Path] = None,
                replay_dwells: bool = True, subscribe: bool = False, read: bool = False) -> dict:
    """Drive ``rec``'s day in bare SUMO until ``end_s`` [s]: the same inputs, the same buses
    added at the same simulated seconds on the same routes (untracked: nothing read back) and,
    with ``replay_dwells``, the engine's dwells and removals applied after the same steps.
    ``subscribe`` adds the buses tracked (SUMO computes the co-simulation's subscriptions each
    step; nothing is read): an ablation of what SUMO's own step costs inside the co-simulation.
    ``read`` (implies ``subscribe``) also reads every step's results as the co-simulation does
    (:meth:`SumoSession.step`: subscriptions, arrivals, teleports, stop events into arrays),
    with no engine behind it: the libsumo calls between steps without the engine's Python.

    Returns ``wall_s`` (SUMO's start to its close), ``loop_s`` (the step loop only),
    ``own_step_s`` (SUMO's own stepping), ``steps``, ``buses_inserted``, ``dwells_replayed``,
    ``removals_replayed``, ``refused`` (replayed calls SUMO refused: a bus not where the
    co-simulation had it), ``vehicles_mean`` and ``steps_with_other_vehicle_count`` (None
    where the co-simulation's vehicles were not counted)."""
    t0 = time.perf_counter()
    kwargs = {**rec.kwargs, **({"log_file": log_file} if log_file is not None else {})}
    after = sorted([(t, 0, vid, d) for t, vid, d in rec.dwells] + [(t, 1, vid, 0.0) for t, vid in rec.removals],
                   key=lambda e: (e[0], e[1])) if replay_dwells else []
    counted = rec.vehicles
    subscribe = subscribe or read
    refused = k = j = steps = vehicles = differing = 0
    with SumoSession(*rec.args, **kwargs) as s:
        t_loop = time.perf_counter()
        while s.time_s < end_s - 1e-9:
            while k < len(rec.buses) and rec.buses[k][0] <= s.time_s + 1e-9:
                _, vid, route, dep_m, arr_m, vtype = rec.buses[k]
                s.add_bus(vid, route, depart_pos_m=dep_m, arrival_pos_m=arr_m, type_id=vtype, track=subscribe)
                k += 1
            if read:
                s.step()
            else:
                s.step_only()
            steps += 1
            if counted:  # counted where the co-simulation counted: before the engine's calls
                count = s.vehicle_count()
                vehicles += count
                differing += steps > len(counted) or count != counted[steps - 1]
            while j < len(after) and after[j][0] <= s.time_s + 1e-9:  # what the engine did after this step
                _, kind, vid, dwell_s = after[j]
                j += 1
                try:
                    if kind == 0:
                        s.set_current_stop_duration(vid, dwell_s)
                    else:
                        s.remove_bus(vid) if subscribe else s.remove_untracked(vid)
                except SumoError:  # counted, not hidden
                    refused += 1
        loop_s = time.perf_counter() - t_loop
        own_s = s.sumo_wall_s
    return {"wall_s": time.perf_counter() - t0, "loop_s": loop_s, "own_step_s": own_s, "steps": steps,
            "buses_inserted": k, "dwells_replayed": sum(1 for e in after if e[1] == 0),
            "removals_replayed": sum(1 for e in after if e[1] == 1), "refused": refused,
            "vehicles_mean": round(vehicles / max(steps, 1), 1) if counted else None,
            "steps_with_other_vehicle_count": differing if counted else None}
