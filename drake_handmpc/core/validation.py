"""Small validators shared by every module: they raise ConfigError naming the field.

Validate before anything reaches Drake: NaN in a bound or a state ends in a C++
assertion that surfaces as ``SystemExit``, which no ``except
Exception`` catches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from drake_handmpc.core.errors import ConfigError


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


def shape_in_words(shape: Sequence[int | None]) -> str:
    """An array shape as a user reads it: ``(None, 2)`` is "rows of 2 numbers (any number
    of rows)", ``(3,)`` "3 numbers", ``(2, 2)`` "2 rows of 2 numbers"."""
    shape = tuple(shape)
    if len(shape) == 0:
        return "a single number"
    if len(shape) == 1:
        return "a list of numbers" if shape[0] is None else f"{shape[0]} numbers"
    if len(shape) == 2:
        rows, columns = shape
        each = "numbers" if columns is None else f"{columns} numbers"
        return (f"rows of {each} (any number of rows)" if rows is None
                else f"{rows} rows of {each}")
    return " x ".join("any" if n is None else str(n) for n in shape) + " numbers"


def require_finite_array(name: str, value, shape: Sequence[int | None] | None = None) -> np.ndarray:
    """Returns ``value`` as a float ndarray, or raises if it is non-finite or misshapen.

    ``shape`` may hold ``None`` for a free dimension, e.g. ``(None, 2)``.
    """
    try:
        array = value if isinstance(value, np.ndarray) else np.asarray(value)
        complex_values = array.dtype.kind == "c" or (array.dtype.kind == "O" and any(
            isinstance(item, complex) for item in array.flat))
        if not complex_values:
            array = np.asarray(array, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}={value!r} must be an array of numbers") from None
    if complex_values:  # a float conversion would drop the imaginary part with a warning
        raise ConfigError(f"{name}={value!r} must hold real numbers, not complex ones")
    if shape is not None:
        if array.ndim != len(shape) or any(
            want is not None and have != want for have, want in zip(array.shape, shape, strict=True)
        ):
            raise ConfigError(f"{name} has shape {array.shape}, expected {shape_in_words(shape)}")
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


def require_output_dir(name: str, value):
    """Returns ``value`` as a Path, or raises unless it is (or can become) a writable folder.

    Nothing is created: the nearest existing ancestor must be a folder in which a
    temporary file can be made (and is removed at once). ``name`` is the flag or
    field the path came from, e.g. ``"--out"``.
    """
    import tempfile
    from pathlib import Path

    if value is None or str(value) == "":
        raise ConfigError(f"{name}={value!r} must name a folder")
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{name} {str(path)!r} is a file, not a folder")
    probe = path.absolute()
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"{name} {str(path)!r}: {str(probe)!r} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as error:
        raise ConfigError(
            f"{name} {str(path)!r} is not writable ({probe}: {error.strerror or error})"
        ) from None
    return path


# ---- argparse ``type=`` converters: argparse reports their message after the flag,
# e.g. "argument --repeats: 0 must be an integer >= 1".


def _argument_error(text: str, expected: str):
    import argparse

    return argparse.ArgumentTypeError(f"{text!r} must be {expected}")


def _parse_number(text: str, expected: str) -> float:
    try:
        number = float(text)
    except ValueError:
        raise _argument_error(text, expected) from None
    if not math.isfinite(number):
        raise _argument_error(text, expected)
    return number


def _parse_int(text: str, expected: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise _argument_error(text, expected) from None


def _bounded(text: str, parse, expected: str, accept):
    """``parse(text)``, refused (naming ``expected``) unless ``accept`` holds for it."""
    number = parse(text, expected)
    if not accept(number):
        raise _argument_error(text, expected)
    return number


def finite_float_arg(text: str) -> float:
    """argparse type: a finite number."""
    return _parse_number(text, "a finite number")


def positive_float_arg(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _bounded(text, _parse_number, "a finite number > 0", lambda x: x > 0.0)


def nonnegative_float_arg(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _bounded(text, _parse_number, "a finite number >= 0", lambda x: x >= 0.0)


def positive_int_arg(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _bounded(text, _parse_int, "an integer >= 1", lambda x: x >= 1)


def nonnegative_int_arg(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _bounded(text, _parse_int, "an integer >= 0", lambda x: x >= 0)


def seed_arg(text: str) -> int:
    """argparse type: a random seed, an integer in [0, 2^32)."""
    return _bounded(text, _parse_int, "an integer in [0, 2^32)", lambda x: 0 <= x < 2**32)


def unit_interval_arg(text: str) -> float:
    """argparse type: a number in [0, 1)."""
    return _bounded(text, _parse_number, "a number in [0, 1)", lambda x: 0.0 <= x < 1.0)


def check_push_window(force_n, start_s, duration_s, run_duration_s, *,
                      names=("--push-start", "--push-duration", "--duration")) -> None:
    """Raises unless a push of ``force_n`` N over [start_s, start_s + duration_s] lies
    inside a run of ``run_duration_s`` seconds (a zero push may lie anywhere).

    ``names`` are the flags (or fields) of the start, the push duration and the run
    duration, for the message.
    """
    start_name, duration_name, run_name = names
    if float(force_n) <= 0.0 or float(duration_s) <= 0.0:
        return
    end = float(start_s) + float(duration_s)
    if end > float(run_duration_s) + 1e-9:
        raise ConfigError(
            f"{start_name} {start_s!r} s + {duration_name} {duration_s!r} s ends at {end:g} s, "
            f"after the run ({run_name} {run_duration_s!r} s): the push would not (fully) "
            "happen; lengthen the run or move the push")
