"""Seeded per-trip traffic draws for the replay: how much longer and costlier trips are than planned."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecp.errors import InputError


@dataclass(frozen=True)
class TrafficScenario:
    """Lognormal factors on planned duration and energy; ``correlation`` couples the two draws."""

    name: str
    duration_factor: float = 1.0
    energy_factor: float = 1.0
    duration_sigma: float = 0.05
    energy_sigma: float = 0.05
    correlation: float = 0.7

    def __post_init__(self) -> None:
        for f in ("duration_factor", "energy_factor"):
            if not 0.3 <= getattr(self, f) <= 3.0:
                raise InputError(f"traffic {self.name} {f}: must be in [0.3, 3]")
        for f in ("duration_sigma", "energy_sigma"):
            if not 0.0 <= getattr(self, f) <= 1.0:
                raise InputError(f"traffic {self.name} {f}: must be in [0, 1]")
        if not -1.0 <= self.correlation <= 1.0:
            raise InputError(f"traffic {self.name} correlation: must be in [-1, 1]")

    def draw(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Duration and energy factors for n trips."""
        z1, z2 = rng.standard_normal(n), rng.standard_normal(n)
        ze = self.correlation * z1 + np.sqrt(1.0 - self.correlation ** 2) * z2
        return (self.duration_factor * np.exp(self.duration_sigma * z1 - 0.5 * self.duration_sigma ** 2),
                self.energy_factor * np.exp(self.energy_sigma * ze - 0.5 * self.energy_sigma ** 2))


PRESETS = {
    "free": TrafficScenario("free", 1.0, 1.0, 0.03, 0.03),
    "normal": TrafficScenario("normal", 1.05, 1.08, 0.06, 0.06),
    "heavy": TrafficScenario("heavy", 1.20, 1.30, 0.10, 0.10),
}


def traffic_scenario(name_or_scenario: str | TrafficScenario) -> TrafficScenario:
    if isinstance(name_or_scenario, TrafficScenario):
        return name_or_scenario
    try:
        return PRESETS[name_or_scenario]
    except KeyError:
        raise InputError(f"traffic: unknown scenario {name_or_scenario!r} (known: {', '.join(PRESETS)})") from None
