"""Small hand-checkable instances for the scheduler tests."""

from __future__ import annotations

from scheduler.model import (J_PER_KWH, BatterySpec, Charger, DeadheadLeg, DeadheadMatrix, Fleet, Instance,
                             Timetable, Trip)


def two_terminal_instance(trips: list[tuple[str, float, float, str, str, float]], n_buses: int = 5,
                          n_spares: int = 0, chargers: tuple[Charger, ...] = (), battery: BatterySpec = BatterySpec(),
                          ab_time_s: float = 600.0, depot_time_s: float = 300.0, turnaround_s: float = 300.0) -> Instance:
    """Terminals A and B plus a depot; trips are (id, dep_s, arr_s, origin, destination, energy_kwh)."""
    tt = Timetable(tuple(Trip(i, "L", 0 if o == "A" else 1, d, a, o, t, 10_000.0, e * J_PER_KWH)
                         for i, d, a, o, t, e in trips))
    legs = {("A", "B"): DeadheadLeg(ab_time_s, 10_000.0, 8 * J_PER_KWH),
            ("A", "depot"): DeadheadLeg(depot_time_s, 3_000.0, 3 * J_PER_KWH),
            ("B", "depot"): DeadheadLeg(depot_time_s, 3_000.0, 3 * J_PER_KWH)}
    return Instance(tt, Fleet(n_buses, n_spares, "depot", battery), chargers, DeadheadMatrix.from_legs(legs),
                    min_turnaround_s=turnaround_s)
