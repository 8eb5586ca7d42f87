"""Sweep cases, their fingerprints, the worker references, and the sweep errors.

A case is a small JSON-serializable description (a dict or a dataclass of plain
values) with a stable id derived from its content; a worker is an importable
top-level function named ``"package.module:function"``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING

import numpy as np

from drake_handmpc.core.errors import ConfigError, HandMpcError

if TYPE_CHECKING:
    from drake_handmpc.sweeps.results import SweepResults


class SweepError(HandMpcError):
    """A sweep cannot start or continue (locked folder, corrupt results file)."""


class SweepMismatchError(SweepError):
    """The output folder holds a different sweep; rerun with ``restart=True``."""


class ExecutorUnavailableError(SweepError):
    """The requested executor cannot run here (e.g. Ray is not installed)."""


class SweepInterrupted(SweepError):
    """A signal stopped the sweep; what finished is kept, rerunning resumes.

    Attributes:
        signal_number: the signal that stopped it (``signal.SIGINT`` ...).
        results: the :class:`~drake_handmpc.sweeps.results.SweepResults` recorded so far.
    """

    def __init__(self, message: str, signal_number: int, results: SweepResults):
        super().__init__(message)
        self.signal_number = signal_number
        self.results = results

# --------------------------------------------------------------------------- cases

def _json_default(value):
    """Lets results hold numpy scalars and arrays; anything else is refused."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-serializable")


def canonical_json(value) -> str:
    """The canonical JSON text of ``value``: sorted keys, no spaces, no NaN/inf.

    Raises:
        ConfigError: ``value`` holds something JSON cannot represent exactly.
    """
    try:
        return json.dumps(
            value, sort_keys=True, separators=(",", ":"), allow_nan=False, default=_json_default
        )
    except (TypeError, ValueError) as error:
        shown = repr(value)
        shown = shown if len(shown) <= 300 else shown[:300] + "..."
        raise ConfigError(f"value={shown} is not JSON-serializable without loss: {error}") from None


def fingerprint(value) -> str:
    """SHA-256 (hex) of the canonical JSON of ``value``; a ``str`` is hashed as it is."""
    text = value if isinstance(value, str) else canonical_json(value)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclasses.dataclass(frozen=True)
class SweepCase:
    """One immutable, picklable point of a sweep grid.

    Attributes:
        case_id: the first 16 hex digits of the SHA-256 of ``params_json``; the
            same content gives the same id on every machine and run.
        params_json: the case's canonical JSON text.
    """

    case_id: str
    params_json: str

    @property
    def params(self) -> dict:
        """A fresh dict of the case's parameters (the worker's argument)."""
        return json.loads(self.params_json)


def make_case(params) -> SweepCase:
    """A :class:`SweepCase` from a mapping or a dataclass instance of plain values.

    Note that ids follow content exactly: ``{"x": 1}`` and ``{"x": 1.0}`` differ.

    Raises:
        ConfigError: ``params`` is not a mapping/dataclass, or is not exactly
            JSON-representable (NaN, inf, objects).
    """
    if isinstance(params, SweepCase):
        return params
    if dataclasses.is_dataclass(params) and not isinstance(params, type):
        params = dataclasses.asdict(params)
    if not isinstance(params, Mapping):
        raise ConfigError(f"case={params!r} must be a mapping or a dataclass instance")
    text = canonical_json(dict(params))
    return SweepCase(case_id=fingerprint(text)[:16], params_json=text)


def normalize_cases(cases: Iterable) -> list[SweepCase]:
    """The grid as :class:`SweepCase` objects, in the given order.

    Raises:
        ConfigError: the grid is empty, or two cases have the same content.
    """
    grid = [make_case(case) for case in cases]
    if not grid:
        raise ConfigError("cases=[] must hold at least one case")
    seen: dict[str, str] = {}
    for case in grid:
        if case.case_id in seen:
            raise ConfigError(f"case {case.params_json} appears twice in the grid")
        seen[case.case_id] = case.params_json
    return grid


def grid_fingerprint(grid: Iterable[SweepCase]) -> str:
    """SHA-256 of the sorted case ids: independent of the grid's order."""
    return fingerprint(sorted(case.case_id for case in grid))


# --------------------------------------------------------------------------- workers


def worker_reference(worker) -> str:
    """``"module:function"`` for a worker given as that string or as the function.

    Raises:
        ConfigError: the function is not importable by that name (a lambda, a
            nested function, something defined in ``__main__``).
    """
    if isinstance(worker, str):
        reference = worker
    elif callable(worker):
        module = getattr(worker, "__module__", None)
        name = getattr(worker, "__qualname__", None)
        if not module or not name or module == "__main__" or "<" in name:
            raise ConfigError(
                f"worker={worker!r} must be a top-level function of an importable module"
            )
        reference = f"{module}:{name}"
    else:
        raise ConfigError(f"worker={worker!r} must be a 'module:function' string or a function")
    resolved = resolve_worker(reference)
    if not isinstance(worker, str) and resolved is not worker:
        raise ConfigError(f"worker={worker!r} is not what {reference!r} imports")
    return reference


def resolve_worker(reference: str) -> Callable[[dict], dict]:
    """Imports the worker function named by ``"module:function"``.

    Raises:
        ConfigError: the module or the function does not exist.
    """
    module_name, sep, function_name = str(reference).partition(":")
    if not sep or not module_name or not function_name:
        raise ConfigError(f"worker={reference!r} must look like 'package.module:function'")
    try:
        target = importlib.import_module(module_name)
    except ImportError as error:
        raise ConfigError(f"worker={reference!r}: cannot import {module_name!r}: {error}") from None
    for part in function_name.split("."):
        target = getattr(target, part, None)
        if target is None:
            raise ConfigError(f"worker={reference!r}: {module_name} has no {function_name!r}")
    if not callable(target):
        raise ConfigError(f"worker={reference!r} is not callable")
    return target
