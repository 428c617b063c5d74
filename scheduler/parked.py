"""What a parked bus's auxiliaries draw: one stated rule for every dispatcher (pure).

Rule ``"operator"`` (the default):

* laying over (parked less than ``keep_warm_s`` since its last trip, the driver on board): the
  auxiliaries run as on the road (heating/cooling keeps the cabin at temperature);
* parked longer and not plugged in: HVAC and the base load off, only the standby load
  ``standby_w`` (control units, lights) from the pack; the cabin drifts towards the ambient
  temperature and the HVAC brings it back on the next trip (the co-simulation's cabin model
  pays that energy on the trip);
* plugged in: preconditioning, the full auxiliary load, fed by the charger, not the pack.

A bus that has not driven yet counts as parked since the start of the day.

Rule ``"always_on"`` is the behaviour before this rule: the full load from the pack whenever the
bus is not plugged in (and from the charger while plugged in).

:class:`ParkedAuxRule` is the rule as a value (``[parked]`` in a scenario file); the
co-simulation's executor asks :meth:`ParkedAuxRule.hvac_on` every step, the planner books
:meth:`ParkedAuxRule.planned_energy_j` in each connection's energy balance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ecp.errors import InputError

PARKED_AUX_RULES = ("operator", "always_on")


@dataclass(frozen=True)
class ParkedAuxRule:
    """The parked-bus auxiliary rule (module docstring).

    rule : one of :data:`PARKED_AUX_RULES`.
    keep_warm_s : layover length during which the cabin is kept at temperature [s].
    standby_w : the standby load of a parked, switched-off bus [W].
    """

    rule: str = "operator"
    keep_warm_s: float = 600.0
    standby_w: float = 300.0

    def __post_init__(self) -> None:
        if self.rule not in PARKED_AUX_RULES:
            raise InputError(f"rule: expected one of {', '.join(PARKED_AUX_RULES)}, got {self.rule!r}")
        if not (math.isfinite(self.keep_warm_s) and 0.0 <= self.keep_warm_s <= 86400.0):
            raise InputError(f"keep_warm_s: must be in [0, 86400], got {self.keep_warm_s!r}")
        if not (math.isfinite(self.standby_w) and 0.0 <= self.standby_w <= 20e3):
            raise InputError(f"standby_w: must be in [0, 20000], got {self.standby_w!r}")

    def hvac_on(self, parked_s, plugged) -> np.ndarray:
        """True where a parked bus runs its full auxiliary load (HVAC and base load)."""
        parked = np.asarray(parked_s, dtype=float)
        plug = np.asarray(plugged, dtype=bool)
        if self.rule == "always_on":
            return np.ones(np.broadcast(parked, plug).shape, dtype=bool)
        return plug | (parked < self.keep_warm_s)

    def planned_energy_j(self, gap_s, power_w: float, rewarm_j: float = 0.0) -> np.ndarray:
        """Pack energy a bus parked unplugged for ``gap_s`` [s] needs, in the planner's terms.

        ``power_w`` is the planned auxiliary draw of a bus laying over; ``rewarm_j`` the energy
        that brings a cabin back from ambient to its set point. operator:
        ``P min(g, t_w) + P_sb (g - t_w)+ + min(P (g - t_w)+, E_rewarm)`` (the cabin loses at most
        what keeping it warm would have cost, and at most a whole cold start); always_on: ``P g``.
        """
        g = np.maximum(np.asarray(gap_s, dtype=float), 0.0)
        if self.rule == "always_on":
            return power_w * g
        off = np.maximum(g - self.keep_warm_s, 0.0)
        return (power_w * np.minimum(g, self.keep_warm_s) + min(self.standby_w, power_w) * off
                + np.minimum(power_w * off, rewarm_j))


def parked_aux_power_w(aux_power_w, parked_s, plugged, *, rule: str = "operator",
                       keep_warm_s: float = 600.0, standby_w: float = 300.0) -> tuple[np.ndarray, np.ndarray]:
    """Auxiliary draw of parked buses, split into pack and charger shares [W].

    Parameters
    ----------
    aux_power_w : the bus's auxiliary load on the road at the day's temperature [W] (per bus).
    parked_s : time since the bus arrived from its last trip [s] (per bus; inf if it has not driven).
    plugged : True where the bus is plugged in at a charger.
    rule : one of :data:`PARKED_AUX_RULES` (module docstring).
    keep_warm_s : layover length during which the cabin is kept at temperature [s].
    standby_w : the standby load of a parked, switched-off bus [W].

    Returns
    -------
    pack_w, charger_w : what the pack and the charger supply [W]; pack_w + charger_w is the load.

    Notes
    -----
    operator: pack = aux if parked_s < keep_warm_s and not plugged; min(standby, aux) if unplugged
    beyond it; 0 if plugged (charger = aux). always_on: pack = aux unless plugged.
    """
    if rule not in PARKED_AUX_RULES:
        raise InputError(f"parked aux rule: unknown {rule!r} (known: {', '.join(PARKED_AUX_RULES)})")
    r = ParkedAuxRule(rule, keep_warm_s, standby_w)
    aux = np.asarray(aux_power_w, dtype=float)
    plug = np.asarray(plugged, dtype=bool)
    on = r.hvac_on(parked_s, plug)
    pack = np.where(plug, 0.0, np.where(on, aux, np.minimum(standby_w, aux)))
    return pack, np.where(plug, aux, 0.0)
