"""Per-trip records of the co-simulation: what one bus's trip looked like to its ECP and in
truth, and the trip table row it becomes."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ecp import OnlineECP, Route
from ecp.metrics import wape_at_points_percent
from ecp.online import ECPEstimate, ECPFlag

from ebus.glossary import J_PER_KWH, M_PER_KM

#: A trip also counts as finished when its bus left SUMO within this fraction of the route
#: length from the route's end without a stop at the last bus stop (a terminal stop the bus
#: drove past: SUMO skips a stop it cannot reach in time) [-]. Relative, so that it means the
#: same on a 3 km and a 30 km line: 1 % is 60 m on Adlershof's X1 (5.7 km).
FINISH_TOLERANCE = 0.01
_OFF_ROUTE = int(ECPFlag.OFF_ROUTE)  # a plain int: IntFlag's operators are slow per step
# the fields of an ECPEstimate a trip books, by position
_DISTANCE, _SPEED, _MASS, _CONSUMED, _TRIP, _TIME_LEFT, _FLAGS = (
    ECPEstimate._fields.index(f) for f in ("distance_m", "speed_mps", "mass_kg", "energy_consumed_j",
                                           "energy_trip_j", "time_remaining_s", "flag_bits"))


@dataclass
class TripLog:
    """One trip under way: its predictor and the per-step samples it produced."""

    trip_id: str
    line_id: str
    bus_index: int
    vehicle_id: str
    route: Route
    ecp: OnlineECP
    requested_s: float
    departed_s: Optional[float] = None
    teleported: bool = False  #: SUMO teleported the bus on this trip (it skipped road)
    reached_last_stop: bool = False  #: the bus stopped at its line's last bus stop
    time_s: list = field(default_factory=list)
    distance_true_m: list = field(default_factory=list)
    energy_trip_j: list = field(default_factory=list)
    energy_consumed_j: list = field(default_factory=list)
    time_remaining_s: list = field(default_factory=list)
    distance_ecp_m: list = field(default_factory=list)
    speed_mps: list = field(default_factory=list)
    mass_kg: list = field(default_factory=list)
    flag_bits: int = 0
    off_route_steps: int = 0
    traction_true_j: float = 0.0
    battery_true_j: float = 0.0
    shadow: Optional[object] = None  #: an adaptive ECP run beside ``ecp`` on the same signals
    cabin_at_departure_c: float = float("nan")  #: the true cabin temperature when the trip was started [C]
    energy_trip_adaptive_j: list = field(default_factory=list)
    time_remaining_adaptive_s: list = field(default_factory=list)

    def add(self, t: float, distance_true_m: float, est, traction_j: float, battery_j: float) -> None:
        """Book one step: the true distance [m], the predictor's estimate (an
        :class:`ecp.online.ECPEstimate`) and the step's true traction and battery energy [J]."""
        self.add_values(t, distance_true_m, est, traction_j, battery_j)

    def add_values(self, t: float, distance_true_m: float, est, traction_j: float,
                   battery_j: float) -> None:
        """As :meth:`add`, with ``est`` any sequence of the estimate's fields in their order
        (a row of :meth:`ecp.fleet.FleetECP.estimates`)."""
        if self.departed_s is None:
            self.departed_s = t
        self.time_s.append(t)
        self.distance_true_m.append(distance_true_m)
        self.energy_trip_j.append(est[_TRIP])
        self.energy_consumed_j.append(est[_CONSUMED])
        self.time_remaining_s.append(est[_TIME_LEFT])
        self.distance_ecp_m.append(est[_DISTANCE])
        self.speed_mps.append(est[_SPEED])
        self.mass_kg.append(est[_MASS])
        bits = int(est[_FLAGS])
        self.flag_bits |= bits
        if bits & _OFF_ROUTE:
            self.off_route_steps += 1
        self.traction_true_j += traction_j
        self.battery_true_j += battery_j

    def add_shadow(self, est) -> None:
        self.energy_trip_adaptive_j.append(est.energy_trip_j)
        self.time_remaining_adaptive_s.append(est.time_remaining_s)

    def row(self, arrived_s: float, *, traffic: str, seed: int, bus_id: str) -> dict:
        """Close the trip: its row of the per-trip table."""
        n = len(self.time_s)
        length_m = self.route.length_m
        last_d = self.distance_true_m[-1] if n else 0.0
        finished = self.finished(last_d) and n > 0
        final = self.energy_consumed_j[-1] if n else float("nan")
        ok = n >= 2 and finished and final > 0
        pts = self.route.distance_m - self.route.distance_m[0]
        wape = (wape_at_points_percent(pts, np.asarray(self.distance_true_m),
                                       np.asarray(self.energy_trip_j), final) if ok else np.nan)
        e0 = self.energy_trip_j[0] if n else np.nan
        return dict(
            trip_id=self.trip_id, line_id=self.line_id, bus_id=bus_id, vehicle_id=self.vehicle_id,
            traffic=traffic, seed=seed, requested_departure_s=self.requested_s,
            departure_s=self.departed_s if self.departed_s is not None else np.nan,
            arrival_s=arrived_s, duration_s=(arrived_s - self.departed_s) if n else np.nan,
            distance_km=length_m / M_PER_KM, finished=bool(finished),
            teleported=bool(self.teleported),
            off_route_steps=self.off_route_steps, ecp_flag_bits=self.flag_bits,
            energy_consumed_kwh=final / J_PER_KWH,
            energy_traction_true_kwh=self.traction_true_j / J_PER_KWH,
            energy_battery_true_kwh=self.battery_true_j / J_PER_KWH,
            cabin_at_departure_c=self.cabin_at_departure_c,
            energy_per_km_kwh=final / J_PER_KWH / (length_m / M_PER_KM),
            predicted_at_start_kwh=e0 / J_PER_KWH,
            predicted_duration_at_start_s=self.time_remaining_s[0] if n else np.nan,
            pe_start_percent=100.0 * abs(e0 - final) / final if ok else np.nan,
            wape_percent=wape, samples=n,
        )

    def finished(self, odometer_m: float) -> bool:
        """Did the bus drive its whole route? Never after a teleport (SUMO moved it over road
        it did not drive); otherwise when it stopped at the last bus stop or left SUMO within
        :data:`FINISH_TOLERANCE` of the route's length from its end (``odometer_m``: the
        distance it drove on the trip)."""
        if self.teleported:
            return False
        return self.reached_last_stop or odometer_m >= (1.0 - FINISH_TOLERANCE) * self.route.length_m

    def samples(self) -> dict:
        """The trip's per-step series: the true distance (for plots and WAPE) and what the
        operator saw (the ECP's matched distance, speed, mass and predictions), from which the
        prediction modes learn."""
        return dict(time_s=np.asarray(self.time_s), distance_m=np.asarray(self.distance_true_m),
                    energy_trip_j=np.asarray(self.energy_trip_j),
                    energy_consumed_j=np.asarray(self.energy_consumed_j),
                    time_remaining_s=np.asarray(self.time_remaining_s),
                    distance_ecp_m=np.asarray(self.distance_ecp_m),
                    speed_mps=np.asarray(self.speed_mps), mass_kg=np.asarray(self.mass_kg),
                    **({} if self.shadow is None else dict(
                        energy_trip_adaptive_j=np.asarray(self.energy_trip_adaptive_j),
                        time_remaining_adaptive_s=np.asarray(self.time_remaining_adaptive_s))))
