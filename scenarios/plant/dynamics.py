"""True traction power of all buses at once, through the ECP's own dynamics functions.

``ecp.energy.wheel_force_n`` / ``inverter_power_w`` and ``ecp.loss.drive_line_loss_w`` read
scalar attributes of a ``BusParams`` / ``DriveLine``. Their arithmetic is element-wise, so a
stand-in object whose attributes are arrays over buses evaluates the same formulas for the
whole fleet in one call (no copy of the physics). ``tests/scenarios/plant`` checks this
against the per-bus call with real ``BusParams`` objects, so a change of those functions that
breaks the equivalence fails a test.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ecp.energy import inverter_power_w, wheel_force_n
from ecp.loss import DriveLine, drive_line_loss_w

from .fleet import TrueBus

#: A DriveLine whose fields are arrays over buses (same field names as DriveLine).
StackedDriveLine = dataclasses.make_dataclass(
    "StackedDriveLine", [(f.name, np.ndarray) for f in dataclasses.fields(DriveLine)],
    frozen=True, eq=False)


@dataclass(frozen=True, eq=False)
class FleetDynamics:
    """``BusParams``-shaped stand-in with per-bus arrays (aux excluded: the plant adds it)."""

    rolling_coef: np.ndarray
    aero_coef_kg_per_m: np.ndarray
    effective_mass_factor: np.ndarray
    loss: Callable[[np.ndarray, np.ndarray], np.ndarray]
    aux_power_w: float = 0.0

    @classmethod
    def from_buses(cls, buses: Sequence[TrueBus]) -> "FleetDynamics":
        stacked = StackedDriveLine(**{
            f.name: np.array([getattr(b.drive_line, f.name) for b in buses], dtype=float)
            for f in dataclasses.fields(DriveLine)})

        def loss(speed_mps, force_n):
            return drive_line_loss_w(speed_mps, force_n, stacked)

        arr = lambda name: np.array([getattr(b, name) for b in buses], dtype=float)  # noqa: E731
        return cls(rolling_coef=arr("rolling_coef"), aero_coef_kg_per_m=arr("aero_coef_kg_per_m"),
                   effective_mass_factor=arr("effective_mass_factor"), loss=loss)


def traction(dyn, accel_mps2, speed_mps, mass_kg, grade):
    """Wheel force [N] and inverter DC power [W] (before the regeneration limit) per bus.

    ``dyn`` is a :class:`FleetDynamics` (arrays) or a ``BusParams`` (scalars, one bus).
    A bus at rest (mean speed 0) is held by its brakes: force and inverter power are 0, so a
    standing bus draws only auxiliary power.
    """
    force = wheel_force_n(accel_mps2, speed_mps, mass_kg, dyn, grade)
    moving = np.asarray(speed_mps) > 0.0
    force = np.where(moving, force, 0.0)
    power = np.where(moving, inverter_power_w(speed_mps, force, dyn), 0.0)
    return force, power
