"""Declared checks of configuration fields, and ``validate_fields`` that runs them.

A field says how it is checked where it is declared (``positive(2000.0)``), so
validation is one loop over the fields (nested groups included) instead of lists of
names kept in step with the fields by hand. Every field of a validated dataclass
declares a check or is itself such a dataclass.
"""

# No `from __future__ import annotations`: the config dataclasses built with these
# helpers are read by yaml_load_typed, which needs real annotations.
import dataclasses

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_scalar,
    require_nonnegative,
    require_nonnegative_int,
    require_positive,
    require_positive_int,
)

_CHECK = "check"


def _field(default, check):
    return dataclasses.field(default=default, metadata={_CHECK: check})


def positive(default: float, maximum: float | None = None):
    """A float field that must be finite and > 0 (and <= ``maximum`` if given)."""
    def check(name, value):
        require_positive(name, value)
        if maximum is not None and value > maximum:
            raise ConfigError(f"{name}={value!r} must be <= {maximum!r}")
    return _field(default, check)


def nonnegative(default: float):
    """A float field that must be finite and >= 0."""
    return _field(default, require_nonnegative)


def finite(default: float):
    """A float field that must be finite."""
    return _field(default, require_finite_scalar)


def positive_int(default: int):
    """An integer field >= 1."""
    return _field(default, require_positive_int)


def nonnegative_int(default: int):
    """An integer field >= 0."""
    return _field(default, require_nonnegative_int)


def flag(default: bool):
    """A boolean field (``True`` or ``False``, not a number or a string)."""
    def check(name, value):
        if not isinstance(value, bool):
            raise ConfigError(f"{name}={value!r} must be true or false")
    return _field(default, check)


def one_of(default: str, choices: tuple):
    """A string field that must be one of ``choices``."""
    def check(name, value):
        if value not in choices:
            raise ConfigError(f"{name}={value!r} must be one of {choices}")
    return _field(default, check)


def nonempty_text(default: str):
    """A non-empty string field (e.g. a joint or frame name)."""
    def check(name, value):
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{name}={value!r} must be a non-empty string")
    return _field(default, check)


def validate_fields(obj, prefix: str) -> None:
    """Runs every field's declared check, depth first; nested dataclasses by their own
    fields, named ``prefix.group.field``. Raises ConfigError naming the first bad field,
    or TypeError for a field that declares no check (a programming error)."""
    for item in dataclasses.fields(obj):
        name = f"{prefix}.{item.name}"
        value = getattr(obj, item.name)
        check = item.metadata.get(_CHECK)
        if check is not None:
            check(name, value)
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            validate_fields(value, name)
        else:
            raise TypeError(f"{type(obj).__name__}.{item.name} declares no check")
