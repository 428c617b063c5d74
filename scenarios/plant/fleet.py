"""Per-bus TRUE parameters of the fleet, drawn reproducibly from a seed.

The ECP uses the paper's nominal Table I values; each simulated bus differs from them. Bus
``i`` draws from its own stream ``SeedSequence(seed, spawn_key=(i, 0))``, so adding or
removing buses never changes the others; its sensor-noise and passenger streams are
``spawn_key=(i, 1)`` and ``(i, 2)``.

Distributions (defaults of :class:`FleetDistributions`; U = uniform, N = normal):

====================  ===========================  ===============================================
quantity              default                      source / reasoning
====================  ===========================  ===============================================
empty mass            U(12 500, 13 500) kg         12 m BEB kerb masses of series buses, battery
                                                   size dependent (brief; paper's bus: 288 kWh)
capacity              U{70..90} passengers         12 m city bus type approval range
passenger mass        75 kg                        EU Reg. 1230/2012 mass per passenger
c_r                   U(0.0063, 0.0077)            0.007 (paper, coast-down) +-10 %: tyre
                                                   pressure, temperature, road surface
c_a                   U(3.192, 3.528) kg/m         3.36 (paper) +-5 %: mirrors, wind, body
m_eff / m             U(1.01, 1.03)                1.02 (paper); rotating inertia varies little
loss coefficients     each x U(0.85, 1.15)         DriveLine copper, both iron terms, inverter
                                                   idle and inverter fraction, independently
aux / HVAC power      (2 kW + HVAC(T)) x U(.9,1.1) 2 kW base (air compressor, steering pump,
                                                   24 V DC/DC); heating 400 W/K below 15 C,
                                                   cooling 500 W/K above 22 C: 2 kW at mild,
                                                   ~12 kW at -10 C, ~8.5 kW at 35 C
regen limit           U(100, 150) kW               electrical, at the inverter DC link; the
                                                   friction brakes take the rest
ECAS bias             N(0.019, 0.003)              paper: ECAS over-estimates by 1.9 %
kneeling at stops     Bernoulli(1.0)               paper's bus kneels; set < 1 for a mixed fleet
speed-sensor scale    U(0.99, 1.01)                tyre wear changes the rolling radius
current-sensor offset N(0, 0.2) A                  Hall sensor residual offset after zeroing
====================  ===========================  ===============================================

The ambient temperature is a scenario parameter of :class:`FleetDistributions`.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial
from typing import Any, Mapping

import numpy as np

from ecp.errors import InputError
from ecp.loss import DriveLine, drive_line_loss_w
from ecp.params import BusParams

from ._validate import check_number, check_range, from_mapping

#: DriveLine fields perturbed by ``loss_scale`` (copper, iron, inverter).
PERTURBED_LOSS_FIELDS = ("copper_w_per_nm2", "iron_w_per_radps", "iron_w_per_radps2",
                         "inverter_idle_w", "inverter_loss_fraction")


def hvac_aux_power_w(ambient_temperature_c, *, base_w: float = 2000.0,
                     heating_below_c: float = 15.0, heating_w_per_k: float = 400.0,
                     cooling_above_c: float = 22.0, cooling_w_per_k: float = 500.0) -> np.ndarray:
    """Auxiliary power of a 12 m bus at an ambient temperature [W] (before per-bus scatter).

    Piecewise linear: ``base`` in the comfort band, plus heating below ``heating_below_c``
    and cooling above ``cooling_above_c``.
    """
    t = np.asarray(ambient_temperature_c, dtype=float)
    return (base_w + heating_w_per_k * np.maximum(heating_below_c - t, 0.0)
            + cooling_w_per_k * np.maximum(t - cooling_above_c, 0.0))


@dataclass(frozen=True)
class FleetDistributions:
    """Distributions of the per-bus true parameters; ranges are (low, high) of a uniform.

    See the module docstring for the table with sources. Build from a TOML table with
    :meth:`from_mapping` (unknown keys rejected).
    """

    empty_mass_kg: tuple[float, float] = (12_500.0, 13_500.0)
    capacity_passengers: tuple[int, int] = (70, 90)
    passenger_mass_kg: float = 75.0
    rolling_coef: tuple[float, float] = (0.0063, 0.0077)
    aero_coef_kg_per_m: tuple[float, float] = (3.192, 3.528)
    effective_mass_factor: tuple[float, float] = (1.01, 1.03)
    loss_scale: tuple[float, float] = (0.85, 1.15)
    ambient_temperature_c: float = 18.0
    aux_base_w: float = 2000.0
    heating_below_c: float = 15.0
    heating_w_per_k: float = 400.0
    cooling_above_c: float = 22.0
    cooling_w_per_k: float = 500.0
    aux_scale: tuple[float, float] = (0.9, 1.1)
    regen_limit_w: tuple[float, float] = (100e3, 150e3)
    ecas_bias_mean: float = 0.019
    ecas_bias_std: float = 0.003
    kneel_probability: float = 1.0
    speed_scale: tuple[float, float] = (0.99, 1.01)
    current_offset_std_a: float = 0.2

    def __post_init__(self) -> None:
        o = "FleetDistributions"
        check_range(o, "empty_mass_kg", self.empty_mass_kg, low=1000)
        check_range(o, "capacity_passengers", self.capacity_passengers, low=0)
        if any(int(c) != c for c in self.capacity_passengers):
            raise InputError(f"{o}.capacity_passengers: must be integers, got {self.capacity_passengers!r}")
        check_number(o, "passenger_mass_kg", self.passenger_mass_kg, low=0)
        check_range(o, "rolling_coef", self.rolling_coef, low=0)
        check_range(o, "aero_coef_kg_per_m", self.aero_coef_kg_per_m, low=0)
        check_range(o, "effective_mass_factor", self.effective_mass_factor, low=1)
        check_range(o, "loss_scale", self.loss_scale, low=0)
        check_number(o, "ambient_temperature_c", self.ambient_temperature_c, low=-50, high=60)
        for name in ("aux_base_w", "heating_w_per_k", "cooling_w_per_k"):
            check_number(o, name, getattr(self, name), low=0)
        check_number(o, "heating_below_c", self.heating_below_c)
        check_number(o, "cooling_above_c", self.cooling_above_c, low=self.heating_below_c)
        check_range(o, "aux_scale", self.aux_scale, low=0)
        check_range(o, "regen_limit_w", self.regen_limit_w, low=0)
        check_number(o, "ecas_bias_mean", self.ecas_bias_mean, low=-0.5, high=0.5)
        check_number(o, "ecas_bias_std", self.ecas_bias_std, low=0)
        check_number(o, "kneel_probability", self.kneel_probability, low=0, high=1)
        check_range(o, "speed_scale", self.speed_scale, low=0.5, high=1.5)
        check_number(o, "current_offset_std_a", self.current_offset_std_a, low=0)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "FleetDistributions":
        """From a parsed TOML table; unknown keys raise InputError naming the key."""
        return from_mapping(cls, mapping)


@dataclass(frozen=True)
class TrueBus:
    """The true parameters of one bus (what the ECP does not know).

    Attributes
    ----------
    index : position in the fleet [-]; with ``seed`` it names the bus's random streams.
    seed : fleet seed the bus was drawn from.
    empty_mass_kg : kerb mass [kg].
    capacity_passengers : maximum passengers [-].
    passenger_mass_kg : mass per passenger [kg].
    rolling_coef, aero_coef_kg_per_m, effective_mass_factor : true longitudinal parameters.
    drive_line : true drive line (perturbed loss coefficients).
    aux_power_w : auxiliary power drawn from the HV battery [W].
    regen_limit_w : largest electrical regeneration power at the inverter [W], > 0.
    ecas_bias_fraction : relative ECAS over-estimate of the mass [-].
    kneels : True if the bus kneels at stops with doors open.
    speed_scale : wheel-speed sensor scale factor [-].
    current_offset_a : HV current-sensor offset [A].
    """

    index: int
    seed: int
    empty_mass_kg: float
    capacity_passengers: int
    passenger_mass_kg: float
    rolling_coef: float
    aero_coef_kg_per_m: float
    effective_mass_factor: float
    drive_line: DriveLine
    aux_power_w: float
    regen_limit_w: float
    ecas_bias_fraction: float
    kneels: bool
    speed_scale: float
    current_offset_a: float

    def __post_init__(self) -> None:
        o = "TrueBus"
        check_number(o, "empty_mass_kg", self.empty_mass_kg, low=0, low_open=True)
        if not isinstance(self.capacity_passengers, int) or self.capacity_passengers < 0:
            raise InputError(f"{o}.capacity_passengers: must be an integer >= 0, got {self.capacity_passengers!r}")
        for name in ("passenger_mass_kg", "rolling_coef", "aero_coef_kg_per_m", "aux_power_w"):
            check_number(o, name, getattr(self, name), low=0)
        check_number(o, "effective_mass_factor", self.effective_mass_factor, low=1)
        check_number(o, "regen_limit_w", self.regen_limit_w, low=0)
        check_number(o, "ecas_bias_fraction", self.ecas_bias_fraction, low=-0.5, high=0.5)
        check_number(o, "speed_scale", self.speed_scale, low=0.5, high=1.5)
        check_number(o, "current_offset_a", self.current_offset_a)
        if not isinstance(self.drive_line, DriveLine):
            raise InputError(f"{o}.drive_line: must be an ecp.loss.DriveLine")

    def seed_sequence(self, stream: int) -> np.random.SeedSequence:
        """The bus's random stream: 0 parameters, 1 sensor noise, 2 passengers."""
        return np.random.SeedSequence(self.seed, spawn_key=(self.index, stream))

    def bus_params(self, nominal: BusParams = BusParams()) -> BusParams:
        """This bus as an ``ecp.params.BusParams`` (true values; aux excluded, it is added
        separately by the plant). Used by the per-bus reference loop and tests."""
        return dataclasses.replace(
            nominal, rolling_coef=self.rolling_coef, aero_coef_kg_per_m=self.aero_coef_kg_per_m,
            effective_mass_factor=self.effective_mass_factor, aux_power_w=0.0,
            loss=partial(drive_line_loss_w, drive=self.drive_line))


def draw_bus(index: int, seed: int, dist: FleetDistributions = FleetDistributions(),
             nominal_drive: DriveLine = DriveLine()) -> TrueBus:
    """Draw the true parameters of bus ``index`` of the fleet with ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index, 0)))
    u = lambda r: float(rng.uniform(*r))  # noqa: E731 - one draw per call, fixed order
    empty = u(dist.empty_mass_kg)
    capacity = int(rng.integers(int(dist.capacity_passengers[0]), int(dist.capacity_passengers[1]) + 1))
    c_r, c_a, m_eff = u(dist.rolling_coef), u(dist.aero_coef_kg_per_m), u(dist.effective_mass_factor)
    scales = rng.uniform(*dist.loss_scale, size=len(PERTURBED_LOSS_FIELDS))
    drive = dataclasses.replace(nominal_drive, **{
        name: getattr(nominal_drive, name) * float(k) for name, k in zip(PERTURBED_LOSS_FIELDS, scales)})
    aux = float(hvac_aux_power_w(dist.ambient_temperature_c, base_w=dist.aux_base_w,
                                 heating_below_c=dist.heating_below_c,
                                 heating_w_per_k=dist.heating_w_per_k,
                                 cooling_above_c=dist.cooling_above_c,
                                 cooling_w_per_k=dist.cooling_w_per_k)) * u(dist.aux_scale)
    regen = u(dist.regen_limit_w)
    bias = float(np.clip(rng.normal(dist.ecas_bias_mean, dist.ecas_bias_std), -0.5, 0.5))
    kneels = bool(rng.random() < dist.kneel_probability)
    speed_scale = u(dist.speed_scale)
    offset = float(rng.normal(0.0, dist.current_offset_std_a))
    return TrueBus(index=index, seed=seed, empty_mass_kg=empty, capacity_passengers=capacity,
                   passenger_mass_kg=float(dist.passenger_mass_kg), rolling_coef=c_r,
                   aero_coef_kg_per_m=c_a, effective_mass_factor=m_eff, drive_line=drive,
                   aux_power_w=aux, regen_limit_w=regen, ecas_bias_fraction=bias,
                   kneels=kneels, speed_scale=speed_scale, current_offset_a=offset)


def draw_fleet(n_buses: int, seed: int,
               distributions: FleetDistributions = FleetDistributions()) -> tuple[TrueBus, ...]:
    """Draw ``n_buses`` true buses; bus ``i`` depends only on ``(seed, i, distributions)``."""
    if isinstance(n_buses, bool) or not isinstance(n_buses, (int, np.integer)) or n_buses < 1:
        raise InputError(f"draw_fleet.n_buses: must be an integer >= 1, got {n_buses!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"draw_fleet.seed: must be an integer >= 0, got {seed!r}")
    return tuple(draw_bus(i, int(seed), distributions) for i in range(int(n_buses)))
