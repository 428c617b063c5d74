"""Sensors of the paper's bus and their faults, vectorised over buses.

Defaults of :class:`SensorParams` (std = standard deviation of white Gaussian noise):

=====================  ===============  ======================================================
signal                 default          reasoning
=====================  ===============  ======================================================
GPS position           3 m per axis     consumer GNSS in a city, open sky to light canyon
GPS outliers           p = 0.002/fix,   multipath jumps; flagged in the truth record only
                       30 m per axis
vehicle speed          0.05 m/s,        CAN wheel speed; exactly 0 at rest (wheel-speed
                       x per-bus scale  sensors read no pulses), scale = tyre rolling radius
HV voltage             1 V              ~0.15 % of a 680 V pack
HV current             2 A + offset     Hall sensor, ~0.4 % of 500 A full scale; offset is
                                        per bus (see fleet)
ECAS raw weight        m (1 + bias)     paper: ECAS over-estimates the scale weight by 1.9 %
  acceleration         + 0.04 m a       load transfer on the air bellows: 1 m/s^2 -> +4 %
                                        (~600 kg), sign follows the acceleration
  kneeling             - 0.15 m         bellows on the door side vented while kneeling
  noise                0.4 % of m       bellows pressure ripple
accelerator pedal      wheel power      pressed when the true traction power F v > 1 kW
                       > 1 kW
standstill             v < 0.1 m/s      paper's processing condition
=====================  ===============  ======================================================

The processed ECAS weight of the paper (registered only while standing still, not kneeled,
pedal released; held otherwise) is :func:`process_ecas_weight`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ecp.errors import InputError

from ._validate import check_number, from_mapping

#: Channels of the per-bus noise streams (standard normals unless noted).
NOISE_CHANNELS = ("gps_x", "gps_y", "gps_outlier_u", "gps_outlier_x", "gps_outlier_y",
                  "speed", "ecas", "voltage", "current")
_UNIFORM_CHANNELS = ("gps_outlier_u",)


@dataclass(frozen=True)
class SensorParams:
    """Sensor noise and fault parameters (fleet-wide); see the module table.

    ``current_location`` is ``"battery"`` (the current sensor sees traction + auxiliaries, so
    ``integral(U I dt)`` is the battery's terminal energy) or ``"traction_inverter"`` (the
    paper's sensor: traction inverter DC current only).
    """

    gps_std_m: float = 3.0
    gps_outlier_probability: float = 0.002
    gps_outlier_std_m: float = 30.0
    speed_noise_std_mps: float = 0.05
    voltage_noise_std_v: float = 1.0
    current_noise_std_a: float = 2.0
    ecas_accel_gain_per_mps2: float = 0.04
    ecas_kneel_fraction: float = -0.15
    ecas_noise_fraction: float = 0.004
    pedal_threshold_w: float = 1000.0
    standstill_speed_mps: float = 0.1
    current_location: str = "battery"

    def __post_init__(self) -> None:
        o = "SensorParams"
        for name in ("gps_std_m", "gps_outlier_std_m", "speed_noise_std_mps",
                     "voltage_noise_std_v", "current_noise_std_a", "ecas_noise_fraction",
                     "pedal_threshold_w", "standstill_speed_mps"):
            check_number(o, name, getattr(self, name), low=0)
        check_number(o, "gps_outlier_probability", self.gps_outlier_probability, low=0, high=1)
        check_number(o, "ecas_accel_gain_per_mps2", self.ecas_accel_gain_per_mps2, low=-1, high=1)
        check_number(o, "ecas_kneel_fraction", self.ecas_kneel_fraction, low=-0.9, high=0.9)
        if self.current_location not in ("battery", "traction_inverter"):
            raise InputError(f"SensorParams.current_location: must be 'battery' or "
                             f"'traction_inverter', got {self.current_location!r}")

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "SensorParams":
        """From a parsed TOML table; unknown keys raise InputError naming the key."""
        return from_mapping(cls, mapping)


class NoiseStreams:
    """Per-bus independent noise, drawn in blocks so the per-step path has no bus loop.

    Bus ``i`` owns ``default_rng(seed_sequences[i])``; every ``block_steps`` steps each bus
    draws its next block of ``(block_steps, channels)`` values. A bus's noise therefore never
    depends on how many other buses exist.
    """

    def __init__(self, seed_sequences: Sequence[np.random.SeedSequence], block_steps: int = 256):
        self._rngs = [np.random.default_rng(s) for s in seed_sequences]
        self._block = int(block_steps)
        self._pos = self._block
        self._uniform = np.array([c in _UNIFORM_CHANNELS for c in NOISE_CHANNELS])
        self._buf = np.empty((len(self._rngs), self._block, len(NOISE_CHANNELS)))

    def next(self) -> dict[str, np.ndarray]:
        """One step of noise: channel name -> array (n_buses,)."""
        row = self.next_row()
        return {name: row[:, j] for j, name in enumerate(NOISE_CHANNELS)}

    def next_row(self) -> np.ndarray:
        """One step of noise as a view (n_buses, channels), columns in ``NOISE_CHANNELS``
        order; valid until the next call refills the block."""
        if self._pos == self._block:
            shape = (self._block, len(NOISE_CHANNELS))
            for k, rng in enumerate(self._rngs):
                block = rng.standard_normal(shape)
                block[:, self._uniform] = rng.random((self._block, int(self._uniform.sum())))
                self._buf[k] = block
            self._pos = 0
        row = self._buf[:, self._pos, :]
        self._pos += 1
        return row


def gps_fix(x_m, y_m, noise: Mapping[str, np.ndarray], p: SensorParams):
    """Noisy position [m] in the net's projected coordinates and the outlier flags."""
    outlier = noise["gps_outlier_u"] < p.gps_outlier_probability
    gx = x_m + p.gps_std_m * noise["gps_x"] + np.where(outlier, p.gps_outlier_std_m * noise["gps_outlier_x"], 0.0)
    gy = y_m + p.gps_std_m * noise["gps_y"] + np.where(outlier, p.gps_outlier_std_m * noise["gps_outlier_y"], 0.0)
    return gx, gy, outlier


def measured_speed_mps(speed_mps, scale, noise: Mapping[str, np.ndarray], p: SensorParams):
    """Wheel-speed reading [m/s]: scaled, noisy, never negative, exactly 0 at rest."""
    v = np.asarray(speed_mps, dtype=float)
    return np.where(v > 0.0, np.maximum(v * scale + p.speed_noise_std_mps * noise["speed"], 0.0), 0.0)


def ecas_raw_weight_kg(mass_kg, accel_mps2, kneeling, bias_fraction,
                       noise: Mapping[str, np.ndarray] | np.ndarray, p: SensorParams):
    """Raw ECAS weight estimate [kg] with bias, acceleration, kneeling and noise errors."""
    n = noise["ecas"] if isinstance(noise, Mapping) else noise
    rel = (bias_fraction + p.ecas_accel_gain_per_mps2 * np.asarray(accel_mps2, dtype=float)
           + np.where(kneeling, p.ecas_kneel_fraction, 0.0) + p.ecas_noise_fraction * n)
    return np.asarray(mass_kg, dtype=float) * (1.0 + rel)


def process_ecas_weight(raw_kg, held_kg, standstill, kneeling, pedal_pressed):
    """The paper's processed ECAS weight: registers ``raw`` only when the bus stands still,
    is not kneeled and the accelerator pedal is released; otherwise keeps ``held``."""
    accept = np.asarray(standstill) & ~np.asarray(kneeling) & ~np.asarray(pedal_pressed)
    return np.where(accept, raw_kg, held_kg)
