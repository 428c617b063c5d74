r"""The corrections the prediction modes are composed of, each one step on the way from the
bus's ECP outputs to a mode's traction E_trip [J] and remaining time [s].

Every step is written once, over arrays of samples: the evaluation passes a whole trip, the
on-line path one sample (n = 1). A step with ``needs_model`` reads the line's learned
:class:`~ecp.prediction.line_model.LineModel`; a mode skips those steps on a line that has
none yet (it predicts the ECP's values: there is nothing to add).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Protocol

import numpy as np

from ecp.errors import InputError
from ecp.history import MASS_STEP_KG
from ecp.online import _ARRIVED_M, _ARRIVED_STANDING_M

#: below this speed a sample counts as standing still (the plant's standstill flag) [m/s]
STANDSTILL_MPS = 0.1

from ._kernels import extra_ahead, load_and_dwell_ahead
from .line_model import LineModel
from .samples import ADAPTIVE_COLUMNS, Samples


class Step(Protocol):
    """One correction: ``(e, t)`` in, ``(e, t)`` out, for the samples ``x``."""

    #: the step reads the line's learned model
    needs_model: bool

    def apply(self, model: Optional[LineModel], x: Samples, e: np.ndarray,
              t: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class AdaptiveOutputs:
    """The adaptive ECP's E_trip and remaining time instead of the paper ECP's
    (:class:`ecp.adaptive.AdaptiveECP`: c_r, mass, driver and regeneration limits estimated
    on-line from the bus's own U I)."""

    needs_model = False

    def apply(self, model, x, e, t):
        if x.energy_trip_adaptive_j is None or x.time_remaining_adaptive_s is None:
            raise InputError("prediction mode 'adaptive': the trace has no adaptive ECP columns "
                             f"({', '.join(ADAPTIVE_COLUMNS)}); run the co-simulation with it")
        return (np.asarray(x.energy_trip_adaptive_j, float),
                np.asarray(x.time_remaining_adaptive_s, float))


@dataclass(frozen=True)
class RefittedECP:
    r"""The paper ECP re-run at each sample with what the bus's own history and its operator
    know (issue 11, item 8): acceleration limits fitted from the line's recorded trips instead
    of Table I's, and the loss map with the buses' regeneration limit where it is known
    (:attr:`LineModel.fitted_ecp`; with ``regen_limit=False`` the driver limits only,
    :attr:`LineModel.fitted_driver_ecp`).

    Notes
    -----
    :math:`E_{trip} = E_{consumed} + E_{remaining}(I, v, \tilde m)` (eq. 15) with the samples'
    own consumed energy, matched point (the route point at or before the matched distance),
    speed and processed ECAS mass: the same inputs the bus's ECP used. Where the matched
    distance lies on a route point (to rounding) the bus's tracker may have reported the
    segment before it; there the two differ by the remaining energy of that one segment's
    start (measured: under 0.1 % of E_trip, on under 1 % of samples). The ECP's arrival rule
    (within 1 m of the end, or standing within 15 m) is applied too. A line model without a
    fitted ECP (no trips) leaves ``(e, t)`` as they are.
    """

    regen_limit: bool = True
    needs_model = True

    def apply(self, model, x, e, t):
        ecp = model.fitted_ecp if self.regen_limit else model.fitted_driver_ecp
        if ecp is None:
            return e, t
        idx = model.point_index(np.asarray(x.distance_m, float))
        end_m = float(model.point_m[-1])
        rem = np.empty(idx.size)
        left = np.empty(idx.size)
        for k, (i, v, m, d) in enumerate(zip(idx.tolist(), np.asarray(x.speed_mps, float).tolist(),
                                             np.asarray(x.mass_kg, float).tolist(),
                                             np.asarray(x.distance_m, float).tolist())):
            if end_m - d <= _ARRIVED_M or (v < STANDSTILL_MPS and end_m - d <= _ARRIVED_STANDING_M):
                i = model.point_m.size - 1
            rem[k], left[k] = ecp.remaining(int(i), v, m)
        return np.asarray(x.energy_consumed_j, float) + rem, left


@dataclass(frozen=True)
class LoadAndDwellAhead:
    r"""The passenger load and the dwell at the bus stops still ahead (:mod:`ecp.dwell`).

    Notes
    -----
    With :math:`\bar m` the distance-weighted mean expected mass over the rest of the route
    (:meth:`ecp.dwell.StopHistory.mass_ahead_kg`) and :math:`T_{dwell}` the expected dwell
    ahead, :math:`E_{trip} \mathrel{+}= \partial E/\partial m\,(\bar m - m)` and
    :math:`T \mathrel{+}= T_{dwell}`. The sensitivity is tabled per 50 kg of mass and
    direction (:meth:`LineModel.sensitivity_table`), minus the kinetic term of the bus's
    speed, :math:`m_{eff}/m\,v^2/2`. Below 1 kg of change no correction is made.
    """

    needs_model = True

    def apply(self, model, x, e, t):
        zone, dwell, moment = model.stops.suffix_sums()
        tables, row_of = model.sensitivity_rows(MASS_STEP_KG * np.round(x.mass_kg / MASS_STEP_KG))
        return load_and_dwell_ahead(
            np.asarray(x.distance_m, float), np.asarray(x.speed_mps, float), e, t, zone, dwell,
            moment, model.route.length_m, model.point_m, tables, row_of,
            0.5 * model.ecp.params.effective_mass_factor)


_ALL_OF_ONE = np.zeros(1, np.intp)


def _groups(keys: np.ndarray):
    """(key, indices of its samples) per distinct key."""
    if keys.size == 1:
        yield keys[0], _ALL_OF_ONE
        return
    distinct, inverse = np.unique(keys, return_inverse=True)
    if distinct.size == 1:
        yield distinct[0], np.arange(keys.size)
        return
    for g, key in enumerate(distinct):
        yield key, np.flatnonzero(inverse == g)


@dataclass(frozen=True)
class UnexpectedStopsAhead:
    r"""The expected extra energy and time of the unexpected stops (signals, queues) the
    line's recent trips made at the places still ahead (:class:`ecp.history.LineHistory`):
    :math:`E \mathrel{+}= \sum_{p > I} P_p \Delta E_p(m)`, the mass at 50 kg."""

    needs_model = True

    def apply(self, model, x, e, t):
        hist = model.history
        m = MASS_STEP_KG * np.round(x.mass_kg / MASS_STEP_KG)
        e, t = e.copy(), t.copy()
        d = np.asarray(x.distance_m, float)
        # the processed mass changes at stops only: a handful of masses per trip
        for mass, sel in _groups(m):
            places, extra_e, extra_t = hist.extra(float(mass))
            extra_ahead(d, e, t, sel, places, extra_e, extra_t, 0.5 * hist.bin_m)
        return e, t


@dataclass(frozen=True)
class LearnedScale:
    """The remaining energy times the line's learned :class:`ecp.intervals.RemainingScale`
    (no change while the line has none)."""

    needs_model = True

    def apply(self, model, x, e, t):
        if model.scale is None:
            return e, t
        return model.scale.apply(x.energy_consumed_j, e), t


#: the evidence the trip's own pace starts from [s]: the pace ratio is
#: (elapsed + PACE_PRIOR_S) / (usual elapsed + PACE_PRIOR_S), 1 at departure. Fixed a priori
#: (5 min, a few signal cycles), not tuned on the evaluated runs.
PACE_PRIOR_S = 300.0
#: the pace ratio is clipped to [1/PACE_LIMIT, PACE_LIMIT]
PACE_LIMIT = 3.0


@dataclass(frozen=True)
class OwnPace:
    r"""The remaining time scaled by the trip's own pace so far against the line's usual
    (recent trips') pace: time only, so it reaches the battery energy through the
    auxiliaries (issue 11: the auxiliaries over a congested trip's longer time).

    Notes
    -----
    With :math:`t_e` the time since departure, :math:`\bar t_e(d)` the line's trips' mean
    time to the same distance (:attr:`LineModel.usual_elapsed_s`) and :math:`k` the prior
    evidence :data:`PACE_PRIOR_S`: :math:`\rho = (t_e + k) / (\bar t_e(d) + k)`, clipped to
    :math:`[1/3, 3]`, and :math:`T \mathrel{*}= \rho`. At departure :math:`\rho = 1`: the
    trip has shown nothing yet. Samples without ``elapsed_s`` or a line model without trips
    are left as they are. Reads only the trip's past (its elapsed time and distance now).
    """

    prior_s: float = PACE_PRIOR_S
    needs_model = True

    def apply(self, model, x, e, t):
        usual = model.usual_elapsed_s
        if usual is None or x.elapsed_s is None:
            return e, t
        return e, t * pace_ratio(np.asarray(x.elapsed_s, float),
                                 np.interp(np.asarray(x.distance_m, float), model.point_m, usual),
                                 self.prior_s)


def pace_ratio(elapsed_s, usual_elapsed_s, prior_s: float = PACE_PRIOR_S) -> np.ndarray:
    """:class:`OwnPace`'s ratio: ``(elapsed + prior) / (usual + prior)``, clipped to
    ``[1/PACE_LIMIT, PACE_LIMIT]`` (1 where the elapsed time is not finite)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (np.asarray(elapsed_s, float) + prior_s) / (np.asarray(usual_elapsed_s, float) + prior_s)
    return np.where(np.isfinite(r), np.clip(r, 1.0 / PACE_LIMIT, PACE_LIMIT), 1.0)


#: (samples) -> the expected congestion delay over the rest of the route at each sample [s]
DelayOf = Callable[[Samples], np.ndarray]


@dataclass(frozen=True)
class LiveDelay:
    """The live congestion delay ahead from probe speeds (:mod:`scenarios.live_traffic`),
    added to the remaining time; time only, so it reaches the battery energy through the
    auxiliaries."""

    delay_of: DelayOf
    needs_model = False

    def apply(self, model, x, e, t):
        return e, t + self.delay_of(x)
