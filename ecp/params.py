"""Vehicle and prediction parameters of the on-line ECP (the paper's Table I)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError
from .loss import DEFAULT_LOSS_MAP, LossModel

GRAVITY_MPS2 = 9.81


@dataclass(frozen=True, eq=False)
class BusParams:
    """Parameters of the longitudinal model and of the velocity prediction.

    Defaults are Table I of the paper. The vehicle mass is not a parameter: it is the
    processed ECAS weight, fed on-line.

    Parameters
    ----------
    rolling_coef : rolling resistance coefficient c_r [-].
    aero_coef_kg_per_m : aerodynamic coefficient c_a [kg/m] (F_aero = c_a v^2).
    effective_mass_factor : m_eff / m [-] (rotating inertia), 1.02.
    accel_limit_mps2 : a_x,acc [m/s^2], > 0.
    decel_limit_mps2 : a_x,dec [m/s^2], < 0.
    lateral_accel_limit_mps2 : a_y,max [m/s^2], > 0.
    aux_power_w : auxiliary power drawn from the HV bus [W] (0 in the paper).
    loss : powertrain loss model, (speed [m/s], wheel force [N]) -> loss [W], vectorised.
    """

    rolling_coef: float = 0.007
    aero_coef_kg_per_m: float = 3.36
    effective_mass_factor: float = 1.02
    accel_limit_mps2: float = 0.9
    decel_limit_mps2: float = -0.8
    lateral_accel_limit_mps2: float = 1.5
    aux_power_w: float = 0.0
    loss: LossModel = DEFAULT_LOSS_MAP

    def __post_init__(self) -> None:
        rules = {  # field -> (test, the rule as the message states it)
            "rolling_coef": (lambda x: x >= 0, ">= 0"),
            "aero_coef_kg_per_m": (lambda x: x >= 0, ">= 0"),
            "effective_mass_factor": (lambda x: x >= 1, ">= 1"),
            "accel_limit_mps2": (lambda x: x > 0, "> 0"),
            "decel_limit_mps2": (lambda x: x < 0, "< 0"),
            "lateral_accel_limit_mps2": (lambda x: x > 0, "> 0"),
            "aux_power_w": (lambda x: x >= 0, ">= 0"),
        }
        for name, (ok, rule) in rules.items():
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
                raise InputError(f"BusParams.{name}: must be finite and {rule}, got {value!r}")
        if not callable(self.loss):
            raise InputError("BusParams.loss: must be a callable (speed_mps, force_n) -> loss_w")
