"""Seeded synthetic service days (terminals on a line, depot in the middle) for tests and benchmarks."""

from __future__ import annotations

import numpy as np

from scheduler.model import (J_PER_KWH, BatterySpec, Charger, DeadheadLeg, DeadheadMatrix, Fleet, Instance,
                             Timetable, TouTariff, Trip)

DEFAULT_TARIFF = TouTariff(((0.0, 0.12), (6 * 3600.0, 0.25), (10 * 3600.0, 0.18), (16 * 3600.0, 0.30),
                            (20 * 3600.0, 0.15)))


def synthetic_instance(n_lines: int = 2, start_s: float = 5 * 3600.0, end_s: float = 23 * 3600.0,
                       headway_s: float = 900.0, running_time_s: float = 2400.0, kwh_per_km: float = 1.3,
                       speed_mps: float = 5.0, n_buses: int = 10, n_spares: int = 2,
                       battery: BatterySpec = BatterySpec(), terminal_charger_w: float | None = 300e3,
                       depot_charger_w: float = 150e3, terminal_points: int = 2, depot_points: int = 20,
                       turnaround_s: float = 300.0, seed: int = 0) -> Instance:
    """Lines ``L{k}`` between terminals ``T{k}a`` and ``T{k}b``; both directions depart every headway.

    Departure offsets per line are drawn from ``default_rng(seed)``; trip energy = distance x kWh/km.
    """
    rng = np.random.default_rng(seed)
    trips = []
    legs = {}
    for k in range(n_lines):
        a, b = f"T{k}a", f"T{k}b"
        dist = running_time_s * speed_mps
        energy = dist / 1000.0 * kwh_per_km * J_PER_KWH
        offset = float(rng.integers(0, max(1, int(headway_s // 60)))) * 60.0
        for d, (o, t) in enumerate(((a, b), (b, a))):
            for n, dep in enumerate(np.arange(start_s + offset, end_s, headway_s)):
                trips.append(Trip(f"L{k}_{d}_{n:03d}", f"L{k}", d, float(dep), float(dep + running_time_s), o, t,
                                  dist, energy))
        legs[(a, b)] = DeadheadLeg(0.8 * running_time_s, dist, 0.8 * energy)
        for loc in (a, b):
            legs[(loc, "depot")] = DeadheadLeg(600.0 + 120.0 * k, 5000.0 + 1000.0 * k, (5.0 + k) * 1.1 * J_PER_KWH)
    names = sorted({x for pair in legs for x in pair})
    for x in names:
        for y in names:
            if x != y and (x, y) not in legs and (y, x) not in legs:
                legs[(x, y)] = DeadheadLeg(legs[(x, "depot")].time_s + legs[(y, "depot")].time_s,
                                           legs[(x, "depot")].distance_m + legs[(y, "depot")].distance_m,
                                           legs[(x, "depot")].energy_j + legs[(y, "depot")].energy_j)
    chargers = [Charger("C_depot", "depot", depot_charger_w, depot_points)]
    if terminal_charger_w:
        chargers += [Charger(f"C_T{k}a", f"T{k}a", terminal_charger_w, terminal_points) for k in range(n_lines)]
    return Instance(Timetable(tuple(trips)), Fleet(n_buses, n_spares, "depot", battery), tuple(chargers),
                    DeadheadMatrix.from_legs(legs), DEFAULT_TARIFF, turnaround_s)
