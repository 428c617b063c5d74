r"""Auxiliary power of the true bus: a lumped cabin thermal model with a heat pump or heater.

State per bus: the cabin air-and-interior temperature ``T_c``. Each step

.. math:: C \frac{dT_c}{dt} = Q_{hvac} + n_{pax} q_{pax} - (UA + \dot m c_p)(T_c - T_a)

with the envelope conductance ``UA``, the outside-air exchange ``m_dot`` (ventilation plus,
while the doors are open, the door exchange), ``q_pax`` the sensible heat of one passenger.
The climate control delivers the heat that brings the cabin to its set point in
``control_time_s`` (heating below ``heat_set_c``, cooling above ``cool_set_c``, nothing in
between), bounded by its capacity; the electric power is ``Q / COP``. Heating uses a heat pump
whose COP falls with the ambient temperature and a resistive heater (COP 1) below
``heat_pump_min_c`` or when ``heating = "resistive"``. The base load (air compressor,
steering pump, 24 V DC/DC, fans) is per bus (``TrueBus.aux_base_w``) and comes on top.

Numbers (testbed's choice where not stated): ``UA`` = 550 W/K, 0.25 kg/s fresh air and 0.8 kg/s
of air exchanged while the doors are open, chosen so that holding the cabin at 18 C at -10 C
ambient with doors open 15 % of the time and 20 passengers takes about 24 kW of heat, the
heating power D. Goehlich et al. measured on a 12 m bus ("Design of urban electric bus
systems", Design Science 4 (2018) e15, Sec. 2.6.1: about 24 kW to heat to 17 C at -10 C);
``C`` = 1.2 MJ/K (air and interior); 80 W sensible heat per passenger (ASHRAE, adult at rest);
set points 18 C (heating) and 24 C (cooling) within the EN 14750 comfort band; 30 kW heating
and 20 kW cooling capacity; heat-pump COP 2.3 at 0 C changing by 0.06 per K, floor 1.4 (R744/R134a
bus heat pumps). ``preconditioned``: the cabin starts at its set point (the
bus was heated or cooled on the charger) instead of at ambient.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ecp.errors import InputError

from ._validate import check_number, from_mapping

CP_AIR_J_PER_KG_K = 1005.0


@dataclass(frozen=True)
class CabinParams:
    """Cabin and climate-control parameters (fleet-wide); see the module docstring."""

    conductance_w_per_k: float = 550.0
    heat_capacity_j_per_k: float = 1.2e6
    fresh_air_kg_per_s: float = 0.25
    door_air_kg_per_s: float = 0.8
    passenger_heat_w: float = 80.0
    heat_set_c: float = 18.0
    cool_set_c: float = 24.0
    heating_capacity_w: float = 30e3
    cooling_capacity_w: float = 20e3
    heating: str = "heat_pump"
    cop_heat_at_0c: float = 2.3
    cop_heat_per_k: float = 0.06
    cop_heat_min: float = 1.4
    heat_pump_min_c: float = -10.0
    cop_cool: float = 2.5
    control_time_s: float = 120.0
    preconditioned: bool = True

    def __post_init__(self) -> None:
        o = "CabinParams"
        for name in ("conductance_w_per_k", "fresh_air_kg_per_s", "door_air_kg_per_s",
                     "passenger_heat_w", "heating_capacity_w", "cooling_capacity_w",
                     "cop_heat_per_k"):
            check_number(o, name, getattr(self, name), low=0)
        for name in ("heat_capacity_j_per_k", "control_time_s"):
            check_number(o, name, getattr(self, name), low=0, low_open=True)
        for name in ("cop_heat_at_0c", "cop_heat_min", "cop_cool"):
            check_number(o, name, getattr(self, name), low=1.0)
        check_number(o, "heat_set_c", self.heat_set_c, low=-10, high=30)
        check_number(o, "cool_set_c", self.cool_set_c, low=self.heat_set_c, high=40)
        check_number(o, "heat_pump_min_c", self.heat_pump_min_c, low=-50, high=30)
        if self.heating not in ("heat_pump", "resistive"):
            raise InputError(f"{o}.heating: expected one of heat_pump, resistive, got {self.heating!r}")
        if not isinstance(self.preconditioned, bool):
            raise InputError(f"{o}.preconditioned: must be true or false, got {self.preconditioned!r}")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "CabinParams":
        """From a parsed TOML table; unknown keys raise InputError naming the key."""
        return from_mapping(cls, mapping)

    def initial_temperature_c(self, ambient_c) -> np.ndarray:
        """Cabin temperature at start [C]: the set point if preconditioned, else ambient."""
        a = np.asarray(ambient_c, dtype=float)
        if not self.preconditioned:
            return a.copy()
        return np.clip(a, self.heat_set_c, self.cool_set_c)

    def heating_cop(self, ambient_c) -> np.ndarray:
        """Coefficient of performance of heating at the ambient temperature [-]."""
        a = np.asarray(ambient_c, dtype=float)
        if self.heating == "resistive":
            return np.ones_like(a)
        hp = np.maximum(self.cop_heat_at_0c + self.cop_heat_per_k * a, self.cop_heat_min)
        return np.where(a < self.heat_pump_min_c, 1.0, hp)


def cabin_step(p: CabinParams, cabin_c, ambient_c, passengers, doors_open, dt_s: float,
               scale=1.0, on=None):
    r"""Advance the cabin temperatures by ``dt_s`` [s]; returns ``(new_cabin_c, hvac_power_w)``.

    Parameters
    ----------
    cabin_c : array (n,), cabin temperatures [C].
    ambient_c : scalar or (n,), ambient temperature [C].
    passengers : (n,), passengers on board [-].
    doors_open : (n,) bool, doors open in this step.
    scale : per-bus factor on the electric power of the HVAC [-] (unit-to-unit scatter).
    on : (n,) bool, where the climate control runs (None: everywhere); where off the cabin
        drifts with ``Q_0`` alone and draws nothing (a parked, switched-off bus).

    Notes
    -----
    Heat balance without climate control, ``Q_0 = n q_pax - (UA + m_dot c_p)(T_c - T_a)``;
    the heat wanted is ``Q = C (T_set - T_c) / t_ctrl - Q_0`` for the active set point, cut
    at the capacity; the cabin then follows an explicit Euler step of ``C dT/dt = Q + Q_0``
    (stable: ``dt << C / (UA + m_dot c_p)``, about 500 s). Electric power:
    ``P = scale (Q_heat / COP_heat(T_a) + Q_cool / COP_cool)``.
    """
    t = np.asarray(cabin_c, dtype=float)
    amb = np.broadcast_to(np.asarray(ambient_c, dtype=float), t.shape)
    m_dot = p.fresh_air_kg_per_s + np.where(doors_open, p.door_air_kg_per_s, 0.0)
    q0 = np.asarray(passengers, dtype=float) * p.passenger_heat_w \
        - (p.conductance_w_per_k + m_dot * CP_AIR_J_PER_KG_K) * (t - amb)
    c = p.heat_capacity_j_per_k
    want_heat = np.maximum(c * (p.heat_set_c - t) / p.control_time_s - q0, 0.0)
    want_cool = np.maximum(c * (t - p.cool_set_c) / p.control_time_s + q0, 0.0)
    heat = np.where(t < p.cool_set_c, np.minimum(want_heat, p.heating_capacity_w), 0.0)
    cool = np.where(t > p.heat_set_c, np.minimum(want_cool, p.cooling_capacity_w), 0.0)
    if on is not None:
        heat, cool = np.where(on, heat, 0.0), np.where(on, cool, 0.0)
    t_new = t + dt_s * (heat - cool + q0) / c
    power = scale * (heat / p.heating_cop(amb) + cool / p.cop_cool)
    return t_new, power
