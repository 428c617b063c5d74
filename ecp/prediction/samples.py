"""What the prediction modes read: a completed trip as the operator recorded it
(:class:`TripSeries`), and the bus's ECP outputs at a series of samples (:class:`Samples`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Optional

import numpy as np
import pandas as pd

from ecp.errors import InputError

#: The on-line ECPs a bus can run (``ecp_variant``, see :mod:`ebus.glossary`).
ECP_VARIANTS = ("paper", "adaptive")
#: Columns of a recorded co-simulation trace the modes need (the ``*_adaptive`` ones only for
#: the adaptive mode; :data:`ADAPTIVE_COLUMNS`).
RECORDED_COLUMNS = ("trip_id", "line_id", "time_s", "speed_mps", "distance_true_m",
                    "distance_ecp_m", "mass_ecp_kg", "energy_consumed_j", "energy_trip_j",
                    "time_remaining_s", "hv_power_true_w", "traction_power_true_w")
ADAPTIVE_COLUMNS = ("energy_trip_adaptive_j", "time_remaining_adaptive_s")


class Samples(NamedTuple):
    """The bus's ECP outputs at n samples of one trip (1-D float arrays of length n, SI).

    ``energy_trip_j`` and ``time_remaining_s`` are the paper ECP's (eq. 15 and eq. 8 summed);
    ``energy_trip_adaptive_j`` / ``time_remaining_adaptive_s`` the adaptive ECP's where one
    ran (the bus's own or a shadow), else None. ``time_s`` is the samples' clock (the live
    delay reads it); ``elapsed_s`` the time since the trip's departure (the trip's own pace,
    :class:`~ecp.prediction.steps.OwnPace`, reads it; None where not known). A NamedTuple:
    the on-line path builds one per call.
    """

    line_id: str
    distance_m: np.ndarray       #: matched distance from the route's start
    speed_mps: np.ndarray
    mass_kg: np.ndarray          #: processed ECAS mass the ECP used
    energy_consumed_j: np.ndarray
    energy_trip_j: np.ndarray
    time_remaining_s: np.ndarray
    energy_trip_adaptive_j: Optional[np.ndarray] = None
    time_remaining_adaptive_s: Optional[np.ndarray] = None
    time_s: Optional[np.ndarray] = None
    elapsed_s: Optional[np.ndarray] = None

    @classmethod
    def from_estimate(cls, line_id: str, est, ecp_variant: str = "paper",
                      elapsed_s: Optional[float] = None) -> "Samples":
        """One sample from an :class:`ecp.online.ECPEstimate` of the bus's own ECP, which is
        of ``ecp_variant`` (its outputs fill that variant's fields); ``elapsed_s``: the time
        since the trip's departure [s], if known."""
        a = np.array([est.distance_m, est.speed_mps, est.mass_kg, est.energy_consumed_j,
                      est.energy_trip_j, est.time_remaining_s, est.time_s,
                      np.nan if elapsed_s is None else elapsed_s], float)
        e, t = a[4:5], a[5:6]  # views of one array: one allocation per call
        ada = (e, t) if ecp_variant == "adaptive" else (None, None)
        return cls(line_id, a[0:1], a[1:2], a[2:3], a[3:4], e, t, *ada, a[6:7],
                   None if elapsed_s is None else a[7:8])


@dataclass(frozen=True)
class TripSeries:
    """What the operator recorded of one completed trip, one value per sample (SI units).

    ``distance_m`` is the ECP's matched distance from the route's start. ``aux_power_w`` [W] is
    the BMS-measured auxiliary power (battery minus traction power) as a mean over the whole
    trip: it makes the trip's battery energy (:attr:`final_battery_j`, the truth) and is not
    known before the trip ends. ``aux_power_so_far_w`` [W], one value per sample, is what the
    bus knows on-line: the mean of the measured auxiliary power over the samples up to and
    including that one (sample 0: the first sample's value); the battery-basis predictions use
    it. Left out, it is ``aux_power_w`` at every sample (a trip recorded without per-sample
    power). The ECP columns are the bus's own ECP's; ``*_adaptive`` those of an adaptive ECP
    run beside it.
    """

    line_id: str
    time_s: np.ndarray
    distance_m: np.ndarray
    speed_mps: np.ndarray
    mass_kg: np.ndarray
    energy_consumed_j: np.ndarray
    energy_trip_j: np.ndarray
    time_remaining_s: np.ndarray
    aux_power_w: float
    energy_trip_adaptive_j: Optional[np.ndarray] = None
    time_remaining_adaptive_s: Optional[np.ndarray] = None
    group: str = ""  #: the run (day) the trip belongs to: the unit of cross-fitting
    aux_power_so_far_w: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        n = np.shape(self.time_s)
        for name in ("distance_m", "speed_mps", "mass_kg", "energy_consumed_j", "energy_trip_j",
                     "time_remaining_s"):
            if np.shape(getattr(self, name)) != n:
                raise InputError(f"TripSeries.{name}: {np.shape(getattr(self, name))} samples, "
                                 f"time_s has {n}")
        if len(n) != 1 or n[0] < 2:
            raise InputError(f"TripSeries of line {self.line_id!r}: needs at least 2 samples")
        if not (np.isfinite(self.aux_power_w) and self.aux_power_w >= 0):
            raise InputError(f"TripSeries.aux_power_w: must be finite and >= 0, got {self.aux_power_w!r}")
        so_far = (np.full(n, float(self.aux_power_w)) if self.aux_power_so_far_w is None
                  else np.asarray(self.aux_power_so_far_w, float))
        if so_far.shape != n or not np.all(np.isfinite(so_far) & (so_far >= 0)):
            raise InputError(f"TripSeries.aux_power_so_far_w: needs {n[0]} finite values >= 0")
        object.__setattr__(self, "aux_power_so_far_w", so_far)  # frozen: set once, here

    @property
    def elapsed_s(self) -> np.ndarray:
        return self.time_s - self.time_s[0]

    @property
    def final_traction_j(self) -> float:
        return float(self.energy_consumed_j[-1])

    @property
    def final_battery_j(self) -> float:
        return self.final_traction_j + self.aux_power_w * float(self.elapsed_s[-1])

    def samples(self, ecp_variant: str = "paper") -> Samples:
        """The trip's ECP outputs as :class:`Samples`; the recorded ECP columns are of
        ``ecp_variant`` (the bus's own ECP)."""
        f = lambda a: None if a is None else np.asarray(a, float)  # noqa: E731
        e, t = f(self.energy_trip_j), f(self.time_remaining_s)
        ada_e, ada_t = f(self.energy_trip_adaptive_j), f(self.time_remaining_adaptive_s)
        if ecp_variant == "adaptive":
            ada_e, ada_t = e, t
        return Samples(self.line_id, f(self.distance_m), f(self.speed_mps), f(self.mass_kg),
                       f(self.energy_consumed_j), e, t, ada_e, ada_t, f(self.time_s),
                       f(self.elapsed_s))

    @classmethod
    def from_trace(cls, g: pd.DataFrame, group: str = "") -> "TripSeries":
        """From one trip's rows of a co-simulation trace (see :data:`RECORDED_COLUMNS`): the
        auxiliary power per sample is ``hv_power_true_w - traction_power_true_w`` [W]; its
        trip mean is ``aux_power_w``, its running mean ``aux_power_so_far_w`` (both >= 0)."""
        p_aux = g["hv_power_true_w"].to_numpy(float) - g["traction_power_true_w"].to_numpy(float)
        aux = float(np.mean(p_aux))
        so_far = np.maximum(np.cumsum(p_aux) / np.arange(1, p_aux.size + 1), 0.0)
        ada = {k: g[k].to_numpy(float) for k in ADAPTIVE_COLUMNS if k in g}
        return cls(str(g["line_id"].iloc[0]), g["time_s"].to_numpy(float),
                   g["distance_ecp_m"].to_numpy(float), g["speed_mps"].to_numpy(float),
                   g["mass_ecp_kg"].to_numpy(float), g["energy_consumed_j"].to_numpy(float),
                   g["energy_trip_j"].to_numpy(float), g["time_remaining_s"].to_numpy(float),
                   max(aux, 0.0), ada.get("energy_trip_adaptive_j"),
                   ada.get("time_remaining_adaptive_s"), group, so_far)

    @classmethod
    def from_samples(cls, line_id: str, s: dict, aux_power_w: float, group: str = "") -> "TripSeries":
        """From a :meth:`scenarios.cosim.trips.TripLog.samples` dict, which holds no power:
        ``aux_power_w`` [W] is the one value the on-line dispatcher gives the modes (the bus's
        steady auxiliary power), so ``aux_power_so_far_w`` is that value at every sample."""
        return cls(line_id, s["time_s"], s["distance_ecp_m"], s["speed_mps"], s["mass_kg"],
                   s["energy_consumed_j"], s["energy_trip_j"], s["time_remaining_s"],
                   float(aux_power_w), s.get("energy_trip_adaptive_j"),
                   s.get("time_remaining_adaptive_s"), group)
