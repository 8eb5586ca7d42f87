"""Small validators shared by every module: they raise ConfigError naming the field.

Validate before anything reaches Drake: NaN in a bound or a state ends in a C++
assertion that surfaces as ``SystemExit``, which no ``except
Exception`` catches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from drake_handmpc.errors import ConfigError


def require_finite_scalar(name: str, value) -> float:
    """Returns ``value`` as a float, or raises if it is not a finite real number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} must be a finite number") from None
    if isinstance(value, bool) or not math.isfinite(number):
        raise ConfigError(f"{name}={value!r} must be a finite number")
    return number


def require_positive(name: str, value) -> float:
    """Returns ``value`` as a float, or raises unless it is finite and > 0."""
    number = require_finite_scalar(name, value)
    if number <= 0.0:
        raise ConfigError(f"{name}={value!r} must be finite and > 0")
    return number


def require_nonnegative(name: str, value) -> float:
    """Returns ``value`` as a float, or raises unless it is finite and >= 0."""
    number = require_finite_scalar(name, value)
    if number < 0.0:
        raise ConfigError(f"{name}={value!r} must be finite and >= 0")
    return number


def require_positive_int(name: str, value) -> int:
    """Returns ``value`` as an int, or raises unless it is an integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigError(f"{name}={value!r} must be a positive integer")
    return int(value)


def require_nonnegative_int(name: str, value) -> int:
    """Returns ``value`` as an int, or raises unless it is an integer >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ConfigError(f"{name}={value!r} must be a non-negative integer")
    return int(value)


def require_finite_array(name: str, value, shape: Sequence[int | None] | None = None) -> np.ndarray:
    """Returns ``value`` as a float ndarray, or raises if it is non-finite or misshapen.

    ``shape`` may hold ``None`` for a free dimension, e.g. ``(None, 2)``.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} must be an array of numbers") from None
    if shape is not None:
        if array.ndim != len(shape) or any(
            want is not None and have != want for have, want in zip(array.shape, shape, strict=True)
        ):
            raise ConfigError(
                f"{name} has shape {array.shape}, expected {tuple(shape)}"
            )
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{name}={array!r} must be finite (no NaN or inf)")
    return array


def contiguous_index(index):
    """``index`` (a 1-D integer array) as an equivalent ``slice`` when it is a contiguous
    increasing run, else unchanged: slicing is several times cheaper than fancy
    indexing in a 1 kHz loop. Note a slice gives a view where fancy indexing copies."""
    index = np.asarray(index)
    if index.ndim == 1 and index.size > 0 and np.all(np.diff(index) == 1):
        return slice(int(index[0]), int(index[-1]) + 1)
    return index
