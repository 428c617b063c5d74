"""Per-bus reference of :meth:`Plant.step`'s physics: one bus at a time, scalar ``BusParams``.

Not used by the plant. It is the baseline of ``benchmarks/plant_step.py`` and the oracle of
the vectorisation test: the same true physics through real ``ecp.params.BusParams`` objects
(``TrueBus.bus_params``) instead of the fleet's stacked arrays.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .battery import BatteryParams, battery_step
from .dynamics import traction
from .fleet import TrueBus


def reference_step(buses: Sequence[TrueBus], soc, mass_kg, speed_mps, accel_mps2, slope_deg,
                   dt_s: float, battery: BatteryParams = BatteryParams()):
    """True traction power, battery power, current and new SOC, looping over buses.

    Returns a dict of arrays: ``traction_power_w``, ``hv_power_w``, ``hv_current_a``, ``soc``.
    """
    n = len(buses)
    out = {k: np.empty(n) for k in ("traction_power_w", "hv_power_w", "hv_current_a", "soc")}
    for k, bus in enumerate(buses):
        params = bus.bus_params()
        a, v = float(accel_mps2[k]), float(speed_mps[k])
        v_mean = max(v - 0.5 * a * dt_s, 0.0)
        _, p_inv = traction(params, a, v_mean, float(mass_kg[k]), math.tan(math.radians(float(slope_deg[k]))))
        p_trac = max(float(p_inv), -bus.regen_limit_w)
        bat = battery_step(battery, np.array([soc[k]]), np.array([p_trac + bus.aux_power_w]), dt_s)
        out["traction_power_w"][k] = p_trac
        out["hv_power_w"][k] = bat.power_w[0]
        out["hv_current_a"][k] = bat.current_a[0]
        out["soc"][k] = bat.soc[0]
    return out
