"""The prediction modes: one small interface, one object per mode, one registry by name.

A mode turns the bus's ECP outputs at some samples (:class:`~ecp.prediction.samples.Samples`)
and, where it learns, the line's :class:`~ecp.prediction.line_model.LineModel` into a
traction E_trip [J] and a remaining time [s] at each sample. The built-in modes are
compositions of :mod:`ecp.prediction.steps`:

=================  ===========================================================  ===========
name               steps                                                        ecp_variant
=================  ===========================================================  ===========
``paper``          none: the seed paper's on-line ECP                           paper
``traffic_aware``  UnexpectedStopsAhead                                         paper
``adaptive``       AdaptiveOutputs                                              adaptive
``dwell_aux``      LoadAndDwellAhead                                            paper
``calibrated``     LoadAndDwellAhead, UnexpectedStopsAhead, LearnedScale        paper
``paper_fitted``   RefittedECP: the paper's ECP with the bus's own fitted        paper
                   acceleration limits and its known regeneration limit
=================  ===========================================================  ===========

``calibrated`` also carries a P10/P90 (:mod:`ecp.intervals`); every mode can have one once
enough trips are scored (:class:`~ecp.prediction.online.OnlinePredictor`). The modes that
take the live congestion delay (``takes_live_delay``) add a :class:`~ecp.prediction.steps.LiveDelay`
step where live probe speeds are polled (:meth:`ComposedMode.plus`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional, Protocol, runtime_checkable

import numpy as np

from ecp.errors import InputError

from .line_model import LineModel
from .samples import ECP_VARIANTS, Samples
from .steps import (AdaptiveOutputs, LearnedScale, LoadAndDwellAhead, OwnPace, RefittedECP,
                    Step, UnexpectedStopsAhead)


@runtime_checkable
class PredictionMode(Protocol):
    """What the dispatcher's predictor and the evaluation need of a prediction mode."""

    #: the registry name (``prediction_mode`` in a scenario)
    name: str
    #: the on-line ECP a bus must run for this mode ("paper" or "adaptive")
    ecp_variant: str
    #: the mode reads the line's learned model (else it needs no past trips)
    learns: bool
    #: the mode adds the live congestion delay where probe speeds are polled
    takes_live_delay: bool

    def predict(self, model: Optional[LineModel], x: Samples) -> tuple[np.ndarray, np.ndarray]:
        """(traction E_trip [J], remaining time [s]) at each of the samples ``x``."""
        ...


@dataclass(frozen=True)
class ComposedMode:
    """A mode as a sequence of steps applied to the ECP's (E_trip, remaining time).

    Without a line model (a line with no past trips and no prior) the steps that need one
    are skipped: the mode predicts the ECP's values plus the model-free steps.
    """

    name: str
    steps: tuple[Step, ...] = ()
    ecp_variant: str = "paper"
    takes_live_delay: bool = False

    def __post_init__(self) -> None:
        if self.ecp_variant not in ECP_VARIANTS:
            raise InputError(f"prediction mode {self.name!r}: ecp_variant must be one of "
                             f"{', '.join(ECP_VARIANTS)}, got {self.ecp_variant!r}")

    @property
    def learns(self) -> bool:
        return any(s.needs_model for s in self.steps)

    def predict(self, model: Optional[LineModel], x: Samples) -> tuple[np.ndarray, np.ndarray]:
        e = np.asarray(x.energy_trip_j, float)
        t = np.asarray(x.time_remaining_s, float)
        for step in self.steps:
            if model is not None or not step.needs_model:
                e, t = step.apply(model, x, e, t)
        return e, t

    def plus(self, step: Step, name: Optional[str] = None) -> "ComposedMode":
        """This mode with ``step`` appended (named ``name``, default ``<name>+<step>``)."""
        return replace(self, name=name or f"{self.name}+{type(step).__name__}",
                       steps=self.steps + (step,))


@dataclass(frozen=True)
class _Then:
    """Any :class:`PredictionMode` followed by one more step."""

    base: PredictionMode
    step: Step

    def __getattr__(self, name):  # name, ecp_variant, learns, takes_live_delay of the base
        return getattr(self.base, name)

    def predict(self, model, x):
        e, t = self.base.predict(model, x)
        if model is None and self.step.needs_model:
            return e, t
        return self.step.apply(model, x, e, t)


def with_step(mode: PredictionMode, step: Step) -> PredictionMode:
    """``mode`` with ``step`` applied after it (:meth:`ComposedMode.plus` where it has one)."""
    plus = getattr(mode, "plus", None)
    return plus(step) if plus is not None else _Then(mode, step)


_REGISTRY: dict[str, PredictionMode] = {}


def register(mode: PredictionMode) -> PredictionMode:
    """Add ``mode`` to the registry under its name (a name registered twice is an error)."""
    if not isinstance(mode, PredictionMode):
        raise InputError(f"register: {mode!r} is not a PredictionMode")
    if mode.name in _REGISTRY:
        raise InputError(f"prediction mode {mode.name!r} is registered already")
    _REGISTRY[mode.name] = mode
    return mode


def prediction_mode(mode: "str | PredictionMode") -> PredictionMode:
    """The registered mode of that name (a mode object is returned as it is)."""
    if not isinstance(mode, str):
        return mode
    hit = _REGISTRY.get(mode)
    if hit is None:
        raise InputError(f"prediction mode {mode!r} unknown (known: {', '.join(_REGISTRY)})")
    return hit


def registered_names() -> tuple[str, ...]:
    """The names of the registered modes, in registration order."""
    return tuple(_REGISTRY)


PAPER = register(ComposedMode("paper"))
TRAFFIC_AWARE = register(ComposedMode("traffic_aware", (UnexpectedStopsAhead(),),
                                      takes_live_delay=True))
ADAPTIVE = register(ComposedMode("adaptive", (AdaptiveOutputs(),), ecp_variant="adaptive"))
DWELL_AUX = register(ComposedMode("dwell_aux", (LoadAndDwellAhead(),)))
#: ``dwell_aux`` and ``traffic_aware`` together: what the learned scale is calibrated on
CALIBRATED_UNSCALED = ComposedMode("calibrated_unscaled", DWELL_AUX.steps + TRAFFIC_AWARE.steps,
                                   takes_live_delay=True)
CALIBRATED = register(CALIBRATED_UNSCALED.plus(LearnedScale(), name="calibrated"))
#: ``calibrated`` with the remaining time at the trip's own pace so far (:class:`OwnPace`;
#: time only: the battery basis's auxiliaries over a slower day's longer trips). Not
#: registered: measured, it helps on a slower day than the history's and costs a little on
#: the history's own (docs/modes.md, "Learned modes under a changed day")
CALIBRATED_PACED = CALIBRATED.plus(OwnPace(), name="calibrated_paced")
#: "the paper mode gets what the paper's bus had" (issue 11, item 8): Table I's acceleration
#: limits fitted to this bus's own driving history, the loss map with its regeneration limit
PAPER_FITTED = register(ComposedMode("paper_fitted", (RefittedECP(),)))
#: the same with the fitted driver limits only (no regeneration limit): splits the two
PAPER_FITTED_DRIVER = ComposedMode("paper_fitted_driver", (RefittedECP(regen_limit=False),))
#: the built-in modes' names
PREDICTION_MODES = registered_names()
