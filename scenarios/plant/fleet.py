"""Per-bus TRUE parameters of the fleet, drawn reproducibly from a seed.

The ECP uses the paper's nominal Table I values and its own loss map; each simulated bus has
its own powertrain (:mod:`scenarios.plant.powertrain`), cabin (:mod:`scenarios.plant.cabin`)
and parameters. Bus ``i`` draws from its own stream ``SeedSequence(seed, spawn_key=(i, 0))``,
so adding or removing buses never changes the others; its sensor-noise and passenger streams
are ``spawn_key=(i, 1)`` and ``(i, 2)``. The weather (street-level wind) is common to the
fleet: ``SeedSequence(seed, spawn_key=(WEATHER_STREAM,))``.

Distributions (defaults of :class:`FleetDistributions`; U = uniform, N = normal; "testbed"
marks the testbed's own choice):

=====================  ===========================  ===============================================
quantity               default                      source / reasoning
=====================  ===========================  ===============================================
empty mass             U(12 500, 13 500) kg         12 m BEB kerb masses of series buses, battery
                                                    size dependent (paper's bus: 288 kWh)
capacity               U{70..90} passengers         12 m city bus type approval range
passenger mass         75 kg                        EU Reg. 1230/2012 mass per passenger
c_r0 (at rest)         U(0.0050, 0.0064)            with ``(1 + v / 40 m/s)``: 0.006-0.0077 at
                                                    30 km/h, around the paper's coast-down 0.007
C_d, frontal area      U(0.60, 0.75), 8.0 m^2       12 m low-floor bus, 2.55 m x 3.15 m (testbed)
rotating inertia       U(420, 540) kg               6 wheels of ~16 kg m^2 and the rotor through
                                                    the 6.2 reduction, over r^2 (testbed)
loss coefficients      each x U(0.85, 1.15)         copper, hysteresis, eddy, inverter conduction,
                                                    switching and stand-by, independently
regen limit            U(100, 150) kW               electrical, at the inverter DC link; the
                                                    friction brakes take the rest (testbed)
base aux load          2.5 kW x aux_scale           air compressor, steering pump, 24 V DC/DC, fans
HVAC scatter           aux_scale U(0.9, 1.1)        unit-to-unit spread of the HVAC's power
cabin                  :class:`CabinParams`         heat pump / heater, set points, UA, doors
wind at street level   Weibull k=2, mean 2 m/s,     10 m wind of ~4 m/s reduced to bus height in
                       direction U(0, 2 pi)         a city (testbed); one draw for the fleet
ECAS bias              N(0.019, 0.003)              paper: ECAS over-estimates by 1.9 %
kneeling at stops      Bernoulli(1.0)               paper's bus kneels; set < 1 for a mixed fleet
speed-sensor scale     U(0.99, 1.01)                tyre wear changes the rolling radius
current-sensor offset  N(0, 0.2) A                  Hall sensor residual offset after zeroing
=====================  ===========================  ===============================================

The ambient temperature is a scenario parameter of :class:`FleetDistributions`.
:meth:`FleetDistributions.nominal` removes the per-bus scatter (every draw at its centre,
no wind): the ``params`` ablation.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ecp.errors import InputError

from ._validate import check_number, check_range, from_mapping
from .cabin import CP_AIR_J_PER_KG_K, CabinParams
from .powertrain import Powertrain

#: Powertrain fields scaled by ``loss_scale`` (each bus, each field independently).
PERTURBED_LOSS_FIELDS = ("copper_fraction", "hysteresis_fraction", "eddy_fraction",
                         "inverter_conduction_fraction", "inverter_switching_fraction",
                         "inverter_standby_w")
#: spawn key of the fleet's common weather stream (far from any bus index)
WEATHER_STREAM = 2**31 - 1


def _centre(r):
    return 0.5 * (r[0] + r[1])


@dataclass(frozen=True)
class FleetDistributions:
    """Distributions of the per-bus true parameters; ranges are (low, high) of a uniform.

    See the module docstring for the table with sources. Build from a TOML table with
    :meth:`from_mapping` (unknown keys rejected; ``cabin`` is a sub-table).
    """

    empty_mass_kg: tuple[float, float] = (12_500.0, 13_500.0)
    capacity_passengers: tuple[int, int] = (70, 90)
    passenger_mass_kg: float = 75.0
    rolling_coef: tuple[float, float] = (0.0050, 0.0064)
    rolling_speed_mps: float = 40.0
    drag_coef: tuple[float, float] = (0.60, 0.75)
    frontal_area_m2: float = 8.0
    rotating_inertia_kg: tuple[float, float] = (420.0, 540.0)
    loss_scale: tuple[float, float] = (0.85, 1.15)
    ambient_temperature_c: float = 18.0
    aux_base_w: float = 2500.0
    aux_scale: tuple[float, float] = (0.9, 1.1)
    cabin: CabinParams = CabinParams()
    regen_limit_w: tuple[float, float] = (100e3, 150e3)
    wind_mean_mps: float = 2.0
    ecas_bias_mean: float = 0.019
    ecas_bias_std: float = 0.003
    kneel_probability: float = 1.0
    speed_scale: tuple[float, float] = (0.99, 1.01)
    current_offset_std_a: float = 0.2

    def __post_init__(self) -> None:
        o = "FleetDistributions"
        if isinstance(self.cabin, Mapping):
            object.__setattr__(self, "cabin", CabinParams.from_mapping(self.cabin))
        if not isinstance(self.cabin, CabinParams):
            raise InputError(f"{o}.cabin: must be a table of CabinParams, got {self.cabin!r}")
        check_range(o, "empty_mass_kg", self.empty_mass_kg, low=1000)
        check_range(o, "capacity_passengers", self.capacity_passengers, low=0)
        if any(int(c) != c for c in self.capacity_passengers):
            raise InputError(f"{o}.capacity_passengers: must be integers, got {self.capacity_passengers!r}")
        check_number(o, "passenger_mass_kg", self.passenger_mass_kg, low=0)
        check_range(o, "rolling_coef", self.rolling_coef, low=0)
        check_number(o, "rolling_speed_mps", self.rolling_speed_mps, low=0, low_open=True)
        check_range(o, "drag_coef", self.drag_coef, low=0)
        check_number(o, "frontal_area_m2", self.frontal_area_m2, low=0)
        check_range(o, "rotating_inertia_kg", self.rotating_inertia_kg, low=0)
        check_range(o, "loss_scale", self.loss_scale, low=0)
        check_number(o, "ambient_temperature_c", self.ambient_temperature_c, low=-50, high=60)
        check_number(o, "aux_base_w", self.aux_base_w, low=0)
        check_range(o, "aux_scale", self.aux_scale, low=0)
        check_range(o, "regen_limit_w", self.regen_limit_w, low=0)
        check_number(o, "wind_mean_mps", self.wind_mean_mps, low=0, high=30)
        check_number(o, "ecas_bias_mean", self.ecas_bias_mean, low=-0.5, high=0.5)
        check_number(o, "ecas_bias_std", self.ecas_bias_std, low=0)
        check_number(o, "kneel_probability", self.kneel_probability, low=0, high=1)
        check_range(o, "speed_scale", self.speed_scale, low=0.5, high=1.5)
        check_number(o, "current_offset_std_a", self.current_offset_std_a, low=0)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "FleetDistributions":
        """From a parsed TOML table; unknown keys raise InputError naming the key."""
        return from_mapping(cls, mapping)

    def nominal(self) -> "FleetDistributions":
        """The same fleet without per-bus scatter: every range at its centre, no wind.

        Sensor errors (ECAS bias, speed scale, current offset) are left as they are: they
        belong to the ``noise`` ablation.
        """
        point = lambda r: (_centre(r), _centre(r))  # noqa: E731
        cap = int(round(_centre(self.capacity_passengers)))
        return dataclasses.replace(
            self, empty_mass_kg=point(self.empty_mass_kg), capacity_passengers=(cap, cap),
            rolling_coef=point(self.rolling_coef), drag_coef=point(self.drag_coef),
            rotating_inertia_kg=point(self.rotating_inertia_kg), loss_scale=(1.0, 1.0),
            aux_scale=(1.0, 1.0), regen_limit_w=point(self.regen_limit_w), wind_mean_mps=0.0)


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
    rolling_coef : rolling-resistance coefficient at rest, ``c_r0`` [-].
    rolling_speed_mps : speed at which rolling resistance has doubled, ``v_cr`` [m/s].
    drag_area_m2 : ``C_d A`` [m^2].
    powertrain : the bus's drive line (losses, limits, inertia, regeneration limit).
    aux_base_w : base auxiliary load drawn from the HV battery [W].
    hvac_scale : factor on the HVAC's electric power [-].
    wind_speed_mps, wind_from_rad : street-level wind and the direction it blows towards,
        in the net's x-y frame [m/s, rad].
    ecas_bias_fraction : relative ECAS over-estimate of the mass [-].
    kneels : True if the bus kneels at stops with doors open.
    speed_scale : wheel-speed sensor scale factor [-].
    current_offset_a : HV current-sensor offset [A].
    ambient_temperature_c : the weather the bus drives in [C].
    cabin : its cabin and climate control.
    """

    index: int
    seed: int
    empty_mass_kg: float
    capacity_passengers: int
    passenger_mass_kg: float
    rolling_coef: float
    rolling_speed_mps: float
    drag_area_m2: float
    powertrain: Powertrain
    aux_base_w: float
    hvac_scale: float
    wind_speed_mps: float
    wind_from_rad: float
    ecas_bias_fraction: float
    kneels: bool
    speed_scale: float
    current_offset_a: float
    ambient_temperature_c: float = 18.0
    cabin: CabinParams = CabinParams()

    def __post_init__(self) -> None:
        o = "TrueBus"
        check_number(o, "empty_mass_kg", self.empty_mass_kg, low=0, low_open=True)
        if not isinstance(self.capacity_passengers, int) or self.capacity_passengers < 0:
            raise InputError(f"{o}.capacity_passengers: must be an integer >= 0, got {self.capacity_passengers!r}")
        for name in ("passenger_mass_kg", "rolling_coef", "drag_area_m2", "aux_base_w",
                     "hvac_scale", "wind_speed_mps"):
            check_number(o, name, getattr(self, name), low=0)
        check_number(o, "rolling_speed_mps", self.rolling_speed_mps, low=0, low_open=True)
        check_number(o, "wind_from_rad", self.wind_from_rad)
        check_number(o, "ecas_bias_fraction", self.ecas_bias_fraction, low=-0.5, high=0.5)
        check_number(o, "speed_scale", self.speed_scale, low=0.5, high=1.5)
        check_number(o, "current_offset_a", self.current_offset_a)
        check_number(o, "ambient_temperature_c", self.ambient_temperature_c, low=-50, high=60)
        if not isinstance(self.cabin, CabinParams):
            raise InputError(f"{o}.cabin: must be a CabinParams")
        if not isinstance(self.powertrain, Powertrain):
            raise InputError(f"{o}.powertrain: must be a scenarios.plant.powertrain.Powertrain")

    @property
    def regen_limit_w(self) -> float:
        """Largest electrical regeneration power at the inverter [W]."""
        return float(self.powertrain.regen_limit_w)

    @property
    def steady_aux_power_w(self) -> float:
        """This bus's mean auxiliary power in steady state at its ambient temperature [W]
        (20 passengers, doors open 15 % of the time): an expectation, not the per-step draw."""
        return self.aux_base_w + self.hvac_scale * steady_hvac_power_w(self.cabin, self.ambient_temperature_c)

    def seed_sequence(self, stream: int) -> np.random.SeedSequence:
        """The bus's random stream: 0 parameters, 1 sensor noise, 2 passengers."""
        return np.random.SeedSequence(self.seed, spawn_key=(self.index, stream))


def nominal_bus(index: int = 0, *, powertrain: Powertrain = Powertrain(), **changes) -> TrueBus:
    """A bus at the centre of the default distributions, no wind, exact sensors; ``changes``
    override fields (for tests and hand calculations)."""
    base = dict(index=index, seed=0, empty_mass_kg=13_000.0, capacity_passengers=80,
                passenger_mass_kg=75.0, rolling_coef=0.0057, rolling_speed_mps=40.0,
                drag_area_m2=0.675 * 8.0, powertrain=powertrain, aux_base_w=2500.0,
                hvac_scale=1.0, wind_speed_mps=0.0, wind_from_rad=0.0, ecas_bias_fraction=0.019,
                kneels=True, speed_scale=1.0, current_offset_a=0.0)
    base.update(changes)
    return TrueBus(**base)


def draw_weather(seed: int, dist: FleetDistributions) -> tuple[float, float]:
    """Street-level wind of the fleet's day: (speed [m/s], direction it blows towards [rad])."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(WEATHER_STREAM,)))
    # Weibull with shape 2 (Rayleigh): mean = scale * Gamma(1.5) = 0.8862 scale
    speed = float(dist.wind_mean_mps / 0.886227 * rng.weibull(2.0))
    return speed, float(rng.uniform(0.0, 2.0 * np.pi))


def draw_bus(index: int, seed: int, dist: FleetDistributions = FleetDistributions(),
             weather: tuple[float, float] | None = None) -> TrueBus:
    """Draw the true parameters of bus ``index`` of the fleet with ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index, 0)))
    u = lambda r: float(rng.uniform(*r))  # noqa: E731 - one draw per call, fixed order
    empty = u(dist.empty_mass_kg)
    capacity = int(rng.integers(int(dist.capacity_passengers[0]), int(dist.capacity_passengers[1]) + 1))
    c_r, c_d, inertia = u(dist.rolling_coef), u(dist.drag_coef), u(dist.rotating_inertia_kg)
    scales = rng.uniform(*dist.loss_scale, size=len(PERTURBED_LOSS_FIELDS))
    nominal = Powertrain()
    pt = dataclasses.replace(nominal, rotating_inertia_kg=inertia, regen_limit_w=u(dist.regen_limit_w),
                             **{name: getattr(nominal, name) * float(k)
                                for name, k in zip(PERTURBED_LOSS_FIELDS, scales)})
    aux_scale = u(dist.aux_scale)
    bias = float(np.clip(rng.normal(dist.ecas_bias_mean, dist.ecas_bias_std), -0.5, 0.5))
    kneels = bool(rng.random() < dist.kneel_probability)
    speed_scale = u(dist.speed_scale)
    offset = float(rng.normal(0.0, dist.current_offset_std_a))
    wind, towards = weather if weather is not None else draw_weather(seed, dist)
    return TrueBus(index=index, seed=seed, empty_mass_kg=empty, capacity_passengers=capacity,
                   passenger_mass_kg=float(dist.passenger_mass_kg), rolling_coef=c_r,
                   rolling_speed_mps=float(dist.rolling_speed_mps),
                   drag_area_m2=c_d * float(dist.frontal_area_m2), powertrain=pt,
                   aux_base_w=float(dist.aux_base_w) * aux_scale, hvac_scale=aux_scale,
                   wind_speed_mps=wind, wind_from_rad=towards, ecas_bias_fraction=bias,
                   kneels=kneels, speed_scale=speed_scale, current_offset_a=offset,
                   ambient_temperature_c=float(dist.ambient_temperature_c), cabin=dist.cabin)


def draw_fleet(n_buses: int, seed: int,
               distributions: FleetDistributions = FleetDistributions()) -> tuple[TrueBus, ...]:
    """Draw ``n_buses`` true buses; bus ``i`` depends only on ``(seed, i, distributions)``."""
    if isinstance(n_buses, bool) or not isinstance(n_buses, (int, np.integer)) or n_buses < 1:
        raise InputError(f"draw_fleet.n_buses: must be an integer >= 1, got {n_buses!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"draw_fleet.seed: must be an integer >= 0, got {seed!r}")
    weather = draw_weather(int(seed), distributions)
    return tuple(draw_bus(i, int(seed), distributions, weather) for i in range(int(n_buses)))


def steady_aux_power_w(dist: FleetDistributions, passengers: float = 20.0,
                       door_open_fraction: float = 0.15) -> float:
    """Mean auxiliary power of a bus in steady state at the fleet's ambient temperature [W].

    The cabin held at its set point (heating below ``heat_set_c``, cooling above
    ``cool_set_c``), ``passengers`` on board, doors open ``door_open_fraction`` of the time;
    centre of the scatter. What an operator expects from experience (planning), not the
    per-step plant.
    """
    return float(dist.aux_base_w + steady_hvac_power_w(dist.cabin, dist.ambient_temperature_c,
                                                       passengers, door_open_fraction))


def steady_hvac_power_w(c: CabinParams, ambient_c: float, passengers: float = 20.0,
                        door_open_fraction: float = 0.15) -> float:
    """Electric power of the climate control holding the cabin at its set point [W]."""
    t_a = float(ambient_c)
    t_c = float(np.clip(t_a, c.heat_set_c, c.cool_set_c))
    m_dot = c.fresh_air_kg_per_s + door_open_fraction * c.door_air_kg_per_s
    q0 = passengers * c.passenger_heat_w - (c.conductance_w_per_k + m_dot * CP_AIR_J_PER_KG_K) * (t_c - t_a)
    heat = min(max(-q0, 0.0), c.heating_capacity_w) if t_c <= c.heat_set_c else 0.0
    cool = min(max(q0, 0.0), c.cooling_capacity_w) if t_c >= c.cool_set_c else 0.0
    return float(heat / float(c.heating_cop(t_a)) + cool / c.cop_cool)


def cabin_rewarm_energy_j(dist: FleetDistributions) -> float:
    """Electric energy that brings a cabin left at the ambient temperature back to its set
    point [J]: ``C |T_set - T_a| / COP`` (heating below ``heat_set_c``, cooling above
    ``cool_set_c``), at the centre of the HVAC scatter; what a bus parked with its auxiliaries
    off pays on its next trip, at most (:mod:`scheduler.parked`)."""
    c, t_a = dist.cabin, float(dist.ambient_temperature_c)
    scale = _centre(dist.aux_scale)
    if t_a < c.heat_set_c:
        return float(scale * c.heat_capacity_j_per_k * (c.heat_set_c - t_a) / float(c.heating_cop(t_a)))
    if t_a > c.cool_set_c:
        return float(scale * c.heat_capacity_j_per_k * (t_a - c.cool_set_c) / c.cop_cool)
    return 0.0
