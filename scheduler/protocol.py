"""The time-step dispatch protocol shared by the replay executor and the SUMO co-simulation.

Every ``dt`` seconds the executor calls ``dispatcher.observe(now_s, observations)`` with one
:class:`BusObservation` per bus (spares included), then ``dispatcher.control(now_s)`` and applies
the returned commands in order. Executor rules (the co-simulation must follow them too):

* StartTrip needs the bus idle (or charging; charging stops) at the trip origin, ``now >= departure``.
* StartCharging needs the bus idle at the charger's location and a free plug; charging ends by
  itself when ``target_soc`` is reached (the bus becomes idle, still at the charger location).
* Deadhead / CallSpare move an idle or charging bus to a location; CallSpare also marks the spare
  as activated. CancelTrip withdraws a trip that has not started.
* StartTrip is refused below the reserve SOC and less than the minimum turnaround after the bus
  arrived from its last trip (the same rules for every dispatcher, :class:`scheduler.ledger.LedgerRules`).
* With ``charge_when_waiting`` (default) the ledger plugs every idle bus standing at a charger with a
  free plug in (lowest SOC first); a dispatcher's StartCharging takes such a plug over.
* A bus reaching ``soc_min`` while driving is stranded for the rest of the day.
* ``last_trip_*`` fields report the most recently completed trip of the bus exactly, so records do
  not depend on the observation step.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Protocol, Sequence, Union

from ecp.errors import InputError


class BusState(str, enum.Enum):
    IDLE = "idle"
    ON_TRIP = "on_trip"
    CHARGING = "charging"
    DEADHEADING = "deadheading"
    STRANDED = "stranded"


@dataclass(frozen=True)
class BusObservation:
    """What the dispatcher learns about one bus at one time step.

    location is the terminal/depot where the bus stands (None while driving); for DEADHEADING it is
    None and ``destination`` names where the bus is heading (also the trip destination ON_TRIP).
    predicted_trip_energy_j / predicted_arrival_s are the on-line ECP's values for the current trip
    (battery energy); predicted_trip_energy_p90_j the upper bound of its interval, when the
    prediction mode has one.
    """

    bus_id: str
    soc: float
    state: BusState
    location: str | None = None
    destination: str | None = None
    trip_id: str | None = None
    charger_id: str | None = None
    predicted_trip_energy_j: float | None = None
    predicted_trip_energy_p90_j: float | None = None
    predicted_arrival_s: float | None = None
    energy_used_j: float | None = None
    last_trip_id: str | None = None
    last_trip_energy_j: float | None = None
    last_trip_arrival_s: float | None = None
    #: the last trip's energy at the pack's terminals (U x I), the quantity the on-line ECP
    #: predicts; ``last_trip_energy_j`` is what the SOC fell by (times the capacity)
    last_trip_terminal_energy_j: float | None = None
    energy_charged_j: float = 0.0
    #: charging by the shared charge-when-waiting rule (:class:`scheduler.ledger.LedgerRules`);
    #: a dispatcher's StartCharging takes such a plug over
    auto_charging: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.soc, (int, float)) and math.isfinite(self.soc) and 0.0 <= self.soc <= 1.0):
            raise InputError(f"observation of {self.bus_id} soc: must be in [0, 1], got {self.soc!r}")
        if not isinstance(self.state, BusState):
            raise InputError(f"observation of {self.bus_id} state: must be a BusState, got {self.state!r}")
        if self.state == BusState.ON_TRIP and self.trip_id is None:
            raise InputError(f"observation of {self.bus_id} trip_id: required while on a trip")
        if self.state in (BusState.IDLE, BusState.CHARGING) and self.location is None:
            raise InputError(f"observation of {self.bus_id} location: required while {self.state.value}")


# Every command may carry the dispatcher's reason; StartTrip also the trip energy and arrival the
# dispatcher planned the departure on. The ledger writes them into its decisions table.

@dataclass(frozen=True)
class StartTrip:
    bus_id: str
    trip_id: str
    reason: str = ""
    predicted_energy_j: float | None = None
    predicted_arrival_s: float | None = None


@dataclass(frozen=True)
class StartCharging:
    bus_id: str
    charger_id: str
    target_soc: float
    reason: str = ""


@dataclass(frozen=True)
class StopCharging:
    bus_id: str
    reason: str = ""


@dataclass(frozen=True)
class Deadhead:
    bus_id: str
    to_location: str
    reason: str = ""


@dataclass(frozen=True)
class CancelTrip:
    trip_id: str
    reason: str = ""


@dataclass(frozen=True)
class CallSpare:
    bus_id: str
    to_location: str
    reason: str = ""


Command = Union[StartTrip, StartCharging, StopCharging, Deadhead, CancelTrip, CallSpare]


class Dispatcher(Protocol):
    """Anything that can be driven by the time-step loop."""

    mode: str

    def observe(self, now_s: float, observations: Sequence[BusObservation]) -> None: ...

    def control(self, now_s: float) -> Sequence[Command]: ...

    def record(self) -> "DispatchLog": ...


@dataclass(frozen=True)
class Decision:
    time_s: float
    command: Command


@dataclass(frozen=True)
class DispatchLog:
    """Everything a dispatcher decided, in order, plus its re-plan latencies [s]."""

    mode: str
    decisions: tuple[Decision, ...]
    replan_latency_s: tuple[float, ...]
