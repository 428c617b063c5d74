"""Field checks shared by the plant's parameter dataclasses (one-line InputError messages)."""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, TypeVar

import numpy as np

from ecp.errors import InputError

T = TypeVar("T")


def check_number(owner: str, name: str, value: Any, *, low: float | None = None,
                 high: float | None = None, low_open: bool = False,
                 high_open: bool = False) -> None:
    """Raise InputError unless ``value`` is a finite real number inside the given bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{owner}.{name}: must be a number, got {value!r}")
    if not math.isfinite(value):
        raise InputError(f"{owner}.{name}: must be finite, got {value!r}")
    if low is not None and (value <= low if low_open else value < low):
        raise InputError(f"{owner}.{name}: must be {'>' if low_open else '>='} {low}, got {value!r}")
    if high is not None and (value >= high if high_open else value > high):
        raise InputError(f"{owner}.{name}: must be {'<' if high_open else '<='} {high}, got {value!r}")


def check_range(owner: str, name: str, value: Any, *, low: float | None = None,
                high: float | None = None) -> None:
    """Raise InputError unless ``value`` is a (low, high) pair of numbers, low <= high, in bounds."""
    if not isinstance(value, tuple) or len(value) != 2:
        raise InputError(f"{owner}.{name}: must be a (low, high) pair, got {value!r}")
    for v in value:
        check_number(owner, name, v, low=low, high=high)
    if value[0] > value[1]:
        raise InputError(f"{owner}.{name}: low {value[0]!r} is above high {value[1]!r}")


def from_mapping(cls: type[T], mapping: Mapping[str, Any]) -> T:
    """Build a frozen parameter dataclass from a parsed TOML table, rejecting unknown keys.

    Lists become tuples so that (low, high) ranges read from TOML validate.
    """
    if not isinstance(mapping, Mapping):
        raise InputError(f"{cls.__name__}: expected a table, got {type(mapping).__name__}")
    known = {f.name for f in dataclasses.fields(cls) if f.init}
    for key in mapping:
        if key not in known:
            raise InputError(f"{cls.__name__}: unknown key {key!r} (known: {', '.join(sorted(known))})")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in mapping.items()}
    return cls(**values)
