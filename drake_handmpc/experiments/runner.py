"""The one sweep runner every sweep command uses.

A sweep is a grid of *cases*, each a small JSON-serializable description (a
dict or a dataclass of plain values) from which a *worker* builds whatever it
needs (Diagrams do not pickle, so no Drake object ever crosses a process
boundary). The worker is an importable top-level function, referenced as
``"package.module:function"``, that takes the case as a plain dict and returns
a JSON-serializable dict.

Executors
    ``serial`` runs in this process; ``process`` (the default) a
    ``concurrent.futures.ProcessPoolExecutor`` on all cores with the *spawn*
    start method (pydrake and fork do not mix); ``ray`` a local Ray
    (``ray.init(num_cpus=workers)``) or an existing cluster (``ray_address``).
    Ray is the optional ``cluster`` extra; without it the run is refused before
    anything is written. On a cluster every node imports the worker by name, so
    each needs drake_handmpc (the version in the manifest) installed; only the
    driver writes files, so the output folder lives on the driver's machine.

Files in the output folder
    ``manifest.json`` is written first (atomically: temporary file, fsync,
    rename): sweep name, worker, grid fingerprint, scenario fingerprint,
    package version. ``results.jsonl`` holds one JSON record per finished case,
    appended by this process only (workers return records, they never write),
    each line written with one ``write`` then ``fsync``. One append-only file
    rather than one file per case: thousands of cases stay one file that is
    easy to copy and read, and a single writer needs no coordination. A kill
    can only tear the *last* line; it is discarded (and the file truncated to
    the last complete line) on resume. An interrupted sweep so loses at most
    the cases in flight.

Resuming
    Rerunning the same sweep into the same folder skips every case already
    recorded. A case that failed stays failed on resume (a deterministic
    failure would fail again, and a resume should cost only what is left)
    unless ``retry_failed=True``; the retried record is appended and the
    latest record of a case wins. A changed grid, scenario, worker or package
    version is refused with :class:`SweepMismatchError` unless
    ``restart=True``, which moves every output of the old sweep (manifest,
    results, and the results.json, CSV and PNG a command derived from them)
    into ``previous/<UTC time>/``. A corrupt manifest or results file is
    refused with its path and line; ``restart=True`` archives it too. A Ray
    cluster that cannot be reached is refused before the folder is touched.

Derived outputs
    Commands write what they derive from the records through
    :func:`write_derived`: a temporary file renamed over the old one, while
    holding the folder's lock, so no half-written or stale-beside-new file
    is ever seen.

Memory
    A case's worker builds Drake diagrams and returns plain data; the Python
    systems it built are released when it returns
    (:mod:`drake_handmpc.lifetime`), so a long serial sweep keeps a flat memory.

Signals
    The first SIGINT or SIGTERM stops submitting, lets the cases in flight
    finish and records them, then raises :class:`SweepInterrupted`; a second
    one abandons the cases in flight at once. Worker processes ignore SIGINT so
    that Ctrl-C in a terminal (sent to the whole process group) does not kill
    the cases in flight.

Determinism
    :meth:`SweepResults.outcomes` (sorted by case id, timings left out) is the
    same whatever the executor, worker count and interruption history.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import fcntl
import hashlib
import importlib
import json
import math
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from concurrent.futures.process import BrokenProcessPool
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from drake_handmpc.errors import ConfigError, HandMpcError
from drake_handmpc.validation import require_finite_scalar, require_positive, require_positive_int

EXECUTORS = ("serial", "process", "ray")
"""The executor names ``run_sweep`` and ``--executor`` accept."""

MANIFEST_FILENAME = "manifest.json"
RESULTS_FILENAME = "results.jsonl"
LOCK_FILENAME = ".sweep.lock"
ARCHIVE_DIRNAME = "previous"
FORMAT_VERSION = 1

RAY_INSTALL_HINT = (
    'pip install "drake_handmpc[cluster]" (from a checkout: pip install ".[cluster]")'
)

# How long the driver blocks waiting for a result before it looks at the
# signal flags again, in seconds.
_POLL_S = 0.2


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
        results: the :class:`SweepResults` recorded so far.
    """

    def __init__(self, message: str, signal_number: int, results: SweepResults):
        super().__init__(message)
        self.signal_number = signal_number
        self.results = results


class _AbortCase(BaseException):
    """Raised by the second signal inside a case run in-process (serial executor).

    A BaseException so that the case wrapper, which records every ``Exception``
    as a failed case, lets it through.
    """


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


def _utc_now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def execute_case(worker: str, case_id: str, params_json: str) -> dict:
    """Runs one case and returns its record; never raises for the case's own errors.

    This is what every executor calls, in this process or in a worker process.
    A worker that raises (any ``Exception``, or the ``SystemExit`` a failed
    Drake assertion becomes) or returns something that is not a dict of exact
    JSON gives a ``failed`` record with the error type, message and traceback.

    Args:
        worker: ``"module:function"``.
        case_id: the case's id (see :class:`SweepCase`).
        params_json: the case's canonical JSON.

    Returns:
        ``{case_id, case, status, result, error, duration_s, finished_utc,
        host, pid}``; ``status`` is ``"ok"`` or ``"failed"``.
    """
    params = json.loads(params_json)
    start = time.perf_counter()
    result = None
    error = None
    try:
        output = _run_worker(worker, params)
        if not isinstance(output, Mapping):
            raise TypeError(f"worker {worker} returned {type(output).__name__}, not a dict")
        try:
            # The round trip makes the in-memory result what a reload reads back.
            result = json.loads(canonical_json(dict(output)))
        except ConfigError as bad:
            raise TypeError(f"worker {worker} returned a result that is not exact JSON "
                            f"(NaN, inf or an object): {bad}") from None
    except (Exception, SystemExit) as exc:
        error = {
            "type": type(exc).__name__,
            "message": str(exc),
            "traceback": traceback.format_exc(),
        }
    return {
        "case_id": case_id,
        "case": params,
        "status": "ok" if error is None else "failed",
        "result": result,
        "error": error,
        "duration_s": time.perf_counter() - start,
        "finished_utc": _utc_now(),
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }


def _run_worker(worker: str, params: dict):
    """Calls the worker; Drake systems it built and dropped are released afterwards
    (see :mod:`drake_handmpc.lifetime`), so a long sweep keeps a flat memory."""
    from drake_handmpc.lifetime import releasing_new_systems

    function = resolve_worker(worker)

    with releasing_new_systems():
        return function(params)


def _failed_record(case: SweepCase, error_type: str, message: str) -> dict:
    """The record of a case whose worker died or whose task the engine lost."""
    return {
        "case_id": case.case_id,
        "case": case.params,
        "status": "failed",
        "result": None,
        "error": {"type": error_type, "message": message, "traceback": ""},
        "duration_s": 0.0,
        "finished_utc": _utc_now(),
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }


def _init_pool_worker(parent_pid: int) -> None:
    """Process-pool initializer: ignore Ctrl-C, and exit when the driver is gone.

    Ctrl-C goes to the whole process group; the workers finish their case and
    the driver records it. A driver killed outright (SIGKILL, OOM) cannot shut
    the pool down, and a pool worker holds both ends of its task queue, so it
    would wait forever: a daemon thread ends it once it has been reparented.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_when_orphaned, args=(parent_pid,), daemon=True).start()


def _exit_when_orphaned(parent_pid: int, poll_s: float = 0.5) -> None:
    while os.getppid() == parent_pid:
        time.sleep(poll_s)
    os._exit(1)


# --------------------------------------------------------------------------- results


@dataclasses.dataclass(frozen=True)
class SweepResults:
    """The recorded outcome of a sweep (the latest record of each case).

    Attributes:
        out_dir: the sweep's folder.
        manifest: the manifest dict.
        records: one record per recorded case, sorted by ``case_id``.
        n_cases: the grid size (``len(records) < n_cases`` when interrupted).
    """

    out_dir: Path
    manifest: dict
    records: tuple[dict, ...]
    n_cases: int

    @property
    def ok(self) -> list[dict]:
        """Records with status ``ok``."""
        return [r for r in self.records if r["status"] == "ok"]

    @property
    def failed(self) -> list[dict]:
        """Records with status ``failed``."""
        return [r for r in self.records if r["status"] == "failed"]

    @property
    def complete(self) -> bool:
        """Whether every case of the grid has a record."""
        return len(self.records) == self.n_cases

    def outcomes(self) -> list[dict]:
        """The deterministic part of every record, sorted by case id.

        Timings, hosts, process ids and tracebacks are left out; what remains
        (case, status, result, error type and message) is identical whatever
        the executor and the interruption history.
        """
        out = []
        for record in self.records:
            error = record.get("error") or None
            out.append(
                {
                    "case_id": record["case_id"],
                    "case": record["case"],
                    "status": record["status"],
                    "result": record["result"],
                    "error": None if error is None else {
                        "type": error["type"], "message": error["message"]
                    },
                }
            )
        return out

    def to_json(self, path) -> Path:
        """Writes :meth:`outcomes` plus the manifest to ``path`` (atomically)."""
        path = Path(path)
        document = {"manifest": self.manifest, "n_cases": self.n_cases,
                    "outcomes": self.outcomes()}
        _atomic_write_text(path, json.dumps(document, indent=1, sort_keys=True) + "\n")
        return path


def _atomic_write_text(path: Path, text: str) -> None:
    """Write to a temporary sibling, fsync, rename over ``path``, fsync the folder."""
    temporary = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(temporary, "w", encoding="utf-8") as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(temporary, path)
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def read_records(results_path) -> tuple[list[dict], int, int]:
    """Parses a results file, tolerating a torn last line.

    Returns:
        (records, n_good_bytes, n_discarded): every complete record in file
        order; the byte length of the complete part (the file is truncated to
        it before appending); how many trailing lines were discarded (0 or 1).

    Raises:
        SweepError: a line other than the last is not a valid record (that is
            corruption, not a torn write, and is not silently dropped).
    """
    path = Path(results_path)
    if not path.exists():
        return [], 0, 0
    data = path.read_bytes()
    complete_part, newline, tail = data.rpartition(b"\n")
    lines = complete_part.split(b"\n") if newline else []
    records: list[dict] = []
    good_bytes = 0
    # Bytes after the last newline are a torn write: every record is written
    # with its newline in the same write() call.
    discarded = 1 if tail else 0
    for index, line in enumerate(lines):
        try:
            record = json.loads(line.decode("utf-8"))
            valid = isinstance(record, dict) and {"case_id", "status"} <= record.keys()
        except (UnicodeDecodeError, json.JSONDecodeError):
            valid = False
        if valid:
            records.append(record)
            good_bytes += len(line) + 1
        elif index == len(lines) - 1 and not tail:
            discarded = 1  # a garbled last line (e.g. a disk that lost the tail of a block)
        else:
            raise SweepError(f"{path}: line {index + 1} is not a valid record: {line[:200]!r}")
    return records, good_bytes, discarded


def _latest_by_case(records: Iterable[dict]) -> dict[str, dict]:
    latest: dict[str, dict] = {}
    for record in records:
        latest[record["case_id"]] = record
    return latest


def load_results(out_dir) -> SweepResults:
    """Reads a sweep folder written by :func:`run_sweep` (complete or not).

    Raises:
        SweepError: the folder holds no manifest, or its results are corrupt.
    """
    folder = Path(out_dir)
    manifest_path = folder / MANIFEST_FILENAME
    if not manifest_path.exists():
        raise SweepError(f"{folder} holds no {MANIFEST_FILENAME}: not a sweep folder")
    manifest = read_manifest(manifest_path)
    records, _, _ = read_records(folder / RESULTS_FILENAME)
    latest = _latest_by_case(records)
    return SweepResults(
        out_dir=folder,
        manifest=manifest,
        records=tuple(latest[k] for k in sorted(latest)),
        n_cases=int(manifest["n_cases"]),
    )


class _ResultsLog:
    """The append-only results file; this process is its only writer."""

    def __init__(self, path: Path):
        records, good_bytes, discarded = read_records(path)
        self.path = path
        self.records = records
        self.discarded_torn_lines = discarded
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)
        os.ftruncate(self._fd, good_bytes)  # drop a torn last line before appending
        os.lseek(self._fd, good_bytes, os.SEEK_SET)
        os.fsync(self._fd)
        _fsync_dir(path.parent)

    def append(self, record: dict) -> None:
        line = (canonical_json(record) + "\n").encode("utf-8")
        view = memoryview(line)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        os.fsync(self._fd)

    def close(self) -> None:
        os.close(self._fd)


# --------------------------------------------------------------------------- executors


class _SerialBackend:
    """Runs each case in this process, one at a time."""

    capacity = 1

    def __init__(self, worker: str, stop: _StopFlag):
        self._worker = worker
        self._stop = stop
        self._queue: deque[SweepCase] = deque()

    def submit(self, case: SweepCase) -> None:
        self._queue.append(case)

    def in_flight(self) -> int:
        return len(self._queue)

    def wait(self) -> list[dict]:
        case = self._queue.popleft()
        with self._stop.interruptible():
            return [execute_case(self._worker, case.case_id, case.params_json)]

    def abort(self) -> None:
        self._queue.clear()

    def close(self) -> None:
        pass


class _ProcessBackend:
    """A spawn-context process pool; a worker that dies is isolated to its case."""

    def __init__(self, worker: str, workers: int, start_method: str, stop: _StopFlag):
        self._worker = worker
        self._workers = workers
        self._context = multiprocessing.get_context(start_method)
        self._stop = stop
        self._futures: dict = {}
        self._recovered: list[dict] = []  # records found while recovering in submit()
        self._pool = self._new_pool(workers)
        self.capacity = workers

    def _new_pool(self, workers: int) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=workers, mp_context=self._context, initializer=_init_pool_worker,
            initargs=(os.getpid(),),
        )

    def submit(self, case: SweepCase) -> None:
        try:
            future = self._pool.submit(execute_case, self._worker, case.case_id, case.params_json)
        except BrokenProcessPool:
            # A worker died between two waits: the pool refuses new work before any future
            # reports it. Recover now (the records come out of the next wait()), then submit
            # to the fresh pool.
            self._recovered.extend(self._recover_from_broken_pool())
            future = self._pool.submit(execute_case, self._worker, case.case_id, case.params_json)
        self._futures[future] = case

    def in_flight(self) -> int:
        return len(self._futures) + len(self._recovered)

    def wait(self) -> list[dict]:
        records, self._recovered = self._recovered, []
        if not self._futures:
            return records
        done, _ = wait_futures(list(self._futures), timeout=_POLL_S, return_when=FIRST_COMPLETED)
        broken = False
        for future in done:
            case = self._futures.pop(future)
            try:
                records.append(future.result())
            except BrokenProcessPool:
                broken = True
                self._futures[future] = case  # handled below with the others in flight
            except Exception as error:  # e.g. a record that failed to unpickle
                records.append(_failed_record(case, type(error).__name__, str(error)))
        if broken:
            records.extend(self._recover_from_broken_pool())
        return records

    def _recover_from_broken_pool(self) -> list[dict]:
        """A worker process died: rerun each case in flight alone to find the culprit."""
        suspects = list(self._futures.values())
        self._futures.clear()
        self._pool.shutdown(wait=False, cancel_futures=True)
        records = []
        if not self._stop.requested:
            for case in suspects:
                if self._stop.requested:
                    break
                records.append(self._run_isolated(case))
        self._pool = self._new_pool(self._workers)
        return records

    def _run_isolated(self, case: SweepCase) -> dict:
        pool = self._new_pool(1)
        try:
            future = pool.submit(execute_case, self._worker, case.case_id, case.params_json)
            return future.result()
        except BrokenProcessPool:
            pass
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
        self._check_pool_can_run()
        return _failed_record(
            case, "WorkerDied", "the worker process died running this case "
            "(a crash in compiled code, os._exit, or a signal)"
        )

    def _check_pool_can_run(self) -> None:
        """Blames the environment, not the case, when no worker can run anything."""
        pool = self._new_pool(1)
        try:
            pool.submit(os.getpid).result()
        except BrokenProcessPool:
            raise SweepError(
                "the process pool's workers die before running any case; with the spawn "
                "start method each worker re-imports the main module, so run the sweep "
                "from a file or with python -m (not from stdin), or use executor='serial'"
            ) from None
        finally:
            pool.shutdown(wait=False, cancel_futures=True)

    def abort(self) -> None:
        # ProcessPoolExecutor has no public way to stop a running call; its
        # process table is the documented-by-use escape hatch.
        for process in list(getattr(self._pool, "_processes", {}).values()):
            with contextlib.suppress(Exception):
                process.terminate()
        self._futures.clear()
        self._pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def import_ray(address: str | None = None):
    """``ray`` or ExecutorUnavailableError saying how to install it (naming
    ``--ray-address`` when an address was given)."""
    try:
        import ray
    except ImportError:
        what = (f"--ray-address {address!r}" if address
                else "executor 'ray' (--executor ray)")
        raise ExecutorUnavailableError(
            f"{what} needs Ray, which is not installed here: {RAY_INSTALL_HINT}"
        ) from None
    return ray


@dataclasses.dataclass
class RayConnection:
    """A connected Ray: the module, and whether this process started it (and so
    shuts it down)."""

    ray: Any
    owned: bool

    def close(self) -> None:
        if self.owned:
            with contextlib.suppress(Exception):
                self.ray.shutdown()
            self.owned = False


def connect_ray(address: str | None, workers: int | None) -> RayConnection:
    """Connects to the Ray cluster at ``address`` (or starts a local Ray) before a sweep
    touches its folder.

    Raises:
        ExecutorUnavailableError: Ray is not installed, or the cluster cannot be
            reached (the message names ``--ray-address`` and the address).
    """
    ray = import_ray(address)
    # ray.init() itself connects to RAY_ADDRESS when set; then it refuses num_cpus.
    address = address or os.environ.get("RAY_ADDRESS") or None
    if ray.is_initialized():
        return RayConnection(ray, owned=False)
    options = dict(include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    try:
        if address:
            ray.init(address=address, **options)
        else:
            ray.init(num_cpus=workers, **options)
    except Exception as error:  # ConnectionError, RuntimeError, ValueError, ...
        with contextlib.suppress(Exception):
            ray.shutdown()
        where = f"--ray-address {address!r}" if address else "a local Ray"
        raise ExecutorUnavailableError(
            f"{where}: cannot reach the Ray cluster ({type(error).__name__}: "
            f"{' '.join(str(error).split())[:300]}); nothing was run or written"
        ) from None
    return RayConnection(ray, owned=True)


class _RayBackend:
    """Ray tasks, one CPU each; a local Ray unless an address is given."""

    def __init__(self, worker: str, workers: int | None, connection: RayConnection):
        ray = connection.ray
        self._ray = ray
        self._worker = worker
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = max(1, cpus if workers is None else min(cpus, workers))
        # Ray retries tasks whose worker or node died (system failures, not the
        # case's exceptions, which execute_case turns into records).
        self._remote = ray.remote(num_cpus=1, max_retries=2)(execute_case)
        self._refs: dict = {}

    def submit(self, case: SweepCase) -> None:
        ref = self._remote.remote(self._worker, case.case_id, case.params_json)
        self._refs[ref] = case

    def in_flight(self) -> int:
        return len(self._refs)

    def wait(self) -> list[dict]:
        ready, _ = self._ray.wait(list(self._refs), num_returns=1, timeout=_POLL_S)
        records = []
        for ref in ready:
            case = self._refs.pop(ref)
            try:
                records.append(self._ray.get(ref))
            except self._ray.exceptions.RayError as error:
                records.append(_failed_record(case, type(error).__name__, str(error)[:2000]))
        return records

    def abort(self) -> None:
        for ref in list(self._refs):
            with contextlib.suppress(Exception):
                self._ray.cancel(ref, force=True)
        self._refs.clear()

    def close(self) -> None:
        pass  # run_sweep closes the RayConnection it opened


class _StopFlag:
    """Signal bookkeeping: the first signal asks to stop, the second forces it."""

    def __init__(self):
        self.signal_number: int | None = None
        self.count = 0
        self._in_case = False

    @property
    def requested(self) -> bool:
        return self.count >= 1

    @property
    def forced(self) -> bool:
        return self.count >= 2

    def handle(self, signal_number, _frame) -> None:
        self.count += 1
        if self.signal_number is None:
            self.signal_number = signal_number
        if self.forced and self._in_case:
            raise _AbortCase()

    @contextlib.contextmanager
    def interruptible(self):
        self._in_case = True
        try:
            yield
        finally:
            self._in_case = False

    @contextlib.contextmanager
    def installed(self):
        """Installs the handlers for SIGINT and SIGTERM (main thread only)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = {s: signal.signal(s, self.handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for number, handler in previous.items():
                signal.signal(number, handler)


# --------------------------------------------------------------------------- the runner


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _package_version() -> str:
    from drake_handmpc import __version__

    return __version__


def _archive(folder: Path, also: Iterable[Path] = ()) -> Path | None:
    """Moves every output of the old sweep into ``previous/<UTC time>/``.

    Everything in ``folder`` but the lock and ``previous/`` goes (manifest, results,
    and whatever a command derived from them: results.json, CSV, PNG), plus the files
    ``also`` (outputs of the sweep kept outside its folder). The derived outputs go
    first and the manifest last: a kill part-way leaves the old manifest with fewer
    outputs, never old outputs next to a new sweep.
    """
    keep = {LOCK_FILENAME, ARCHIVE_DIRNAME}
    inside = [path for path in folder.iterdir() if path.name not in keep]
    outside = [Path(path) for path in also if Path(path).exists()]
    order = {MANIFEST_FILENAME: 2, RESULTS_FILENAME: 1}
    old = outside + sorted(inside, key=lambda path: (order.get(path.name, 0), path.name))
    if not old:
        return None
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S_%fZ")
    target = folder / ARCHIVE_DIRNAME / stamp
    target.mkdir(parents=True)
    for path in old:
        name = path.name if path.parent == folder else f"{path.parent.name}_{path.name}"
        os.replace(path, target / name)
        _fsync_dir(path.parent)
    _fsync_dir(folder)
    return target


def save_figure(figure, path, lock_folder=None, **savefig_options) -> Path:
    """``figure.savefig`` as a PNG through :func:`write_derived` (atomic, under the lock)."""
    return write_derived(path, lambda temporary: figure.savefig(temporary, format="png",
                                                                **savefig_options),
                         lock_folder)


def read_manifest(path) -> dict:
    """The manifest at ``path``; a corrupt one raises SweepError with its path and line.

    Raises:
        SweepError: the file is not JSON, not a mapping, or lacks a manifest key.
    """
    path = Path(path)
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as error:
        raise SweepError(f"{path}: corrupt manifest (not UTF-8 text: {error}); rerun with "
                         "--restart to archive it and start over") from None
    except json.JSONDecodeError as error:
        raise SweepError(f"{path}: corrupt manifest, line {error.lineno} column "
                         f"{error.colno}: {error.msg}; rerun with --restart to archive it "
                         "and start over") from None
    missing = [key for key in (*_COMPARED_MANIFEST_KEYS, "n_cases")
               if not isinstance(manifest, dict) or key not in manifest]
    if missing or not isinstance(manifest.get("n_cases"), int):
        raise SweepError(f"{path}: corrupt manifest (line 1: missing or invalid "
                         f"{missing or ['n_cases']}); rerun with --restart to archive it "
                         "and start over")
    return manifest


def write_derived(path, write: Callable[[Path], Any], lock_folder=None) -> Path:
    """Writes an output derived from a sweep (results.json, CSV, PNG) atomically, while
    holding the sweep folder's lock.

    ``write(temporary_path)`` writes the file; it is then renamed over ``path``. The
    lock is that of ``lock_folder`` (default: ``path``'s folder), so a derived output
    never lands while another process runs or restarts the sweep there.

    Raises:
        SweepError: another sweep holds the folder's lock.
    """
    path = Path(path)
    folder = Path(lock_folder) if lock_folder is not None else path.parent
    folder.mkdir(parents=True, exist_ok=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock_fd = os.open(folder / LOCK_FILENAME, os.O_WRONLY | os.O_CREAT, 0o644)
    temporary = path.with_name(f".{path.name}.tmp{os.getpid()}{path.suffix}")
    try:
        try:
            fcntl.flock(lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepError(f"another sweep is running in {folder}; {path.name} was not "
                             "written") from None
        try:
            write(temporary)
            with open(temporary, "rb") as stream:
                os.fsync(stream.fileno())
            os.replace(temporary, path)
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temporary)
        _fsync_dir(path.parent)
    finally:
        os.close(lock_fd)
    return path


_COMPARED_MANIFEST_KEYS = (
    "format_version", "sweep_name", "worker", "grid_fingerprint", "scenario_fingerprint",
    "package_version",
)


def _mismatches(old: dict, new: dict) -> list[str]:
    return [
        f"{key}: recorded {old.get(key)!r}, now {new.get(key)!r}"
        for key in _COMPARED_MANIFEST_KEYS
        if old.get(key) != new.get(key)
    ]


def run_sweep(
    cases: Iterable,
    worker,
    out_dir,
    *,
    executor: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    restart: bool = False,
    retry_failed: bool = False,
    progress: bool = True,
    sweep_name: str = "sweep",
    sweep_fingerprint=None,
    start_method: str = "spawn",
    outputs: Iterable = (),
) -> SweepResults:
    """Runs (or resumes) a sweep and returns every case's latest record.

    Args:
        cases: the grid: mappings or dataclass instances of plain JSON values.
        worker: ``"module:function"`` (or that function): ``f(case: dict) -> dict``.
        out_dir: the sweep's folder (created if missing).
        executor: ``"serial"``, ``"process"`` or ``"ray"``.
        workers: parallel cases; default all cores of this machine (process)
            or all CPUs of the Ray cluster (ray). Ignored by ``serial``.
        ray_address: an existing Ray cluster (``"ray://host:10001"``, ``"auto"``);
            ``None`` starts a local Ray with ``num_cpus=workers``.
        restart: archive an existing sweep in ``out_dir`` and start over.
        retry_failed: rerun cases recorded as failed (otherwise kept as failed).
        progress: show a tqdm bar (done, failed, ETA) on stderr.
        sweep_name: the name recorded in the manifest (e.g. ``"push-map"``).
        sweep_fingerprint: anything JSON-serializable (or a string) describing
            what the grid does not: the scenario, the worker's fixed settings.
            A different one is refused on resume.
        start_method: multiprocessing start method of the process pool,
            ``"spawn"`` or ``"forkserver"`` (never fork: pydrake holds threads).
        outputs: files outside ``out_dir`` derived from this sweep; ``restart``
            archives them with it (everything inside ``out_dir`` is archived anyway).

    Returns:
        The :class:`SweepResults`, complete.

    Raises:
        ConfigError: invalid arguments (checked before anything is written).
        ExecutorUnavailableError: ``executor="ray"`` without Ray installed, or a
            Ray cluster that cannot be reached (checked before anything is written).
        SweepError: a corrupt manifest or results file (its path and line;
            ``restart`` archives it), or another sweep running in ``out_dir``.
        SweepMismatchError: ``out_dir`` holds another sweep and ``restart`` is False.
        SweepInterrupted: SIGINT/SIGTERM stopped it; rerun the same call to resume.
    """
    # ---- everything is checked before the folder is touched
    if executor not in EXECUTORS:
        raise ConfigError(f"executor={executor!r} must be one of {EXECUTORS}")
    if workers is not None:
        workers = require_positive_int("workers", workers)
    if start_method not in ("spawn", "forkserver"):
        raise ConfigError(f"start_method={start_method!r} must be 'spawn' or 'forkserver'")
    if ray_address is not None and executor != "ray":
        raise ConfigError(f"ray_address={ray_address!r} is only used with executor='ray'")
    grid = normalize_cases(cases)
    worker_ref = worker_reference(worker)
    if executor == "ray":
        import_ray(ray_address)
    manifest = {
        "format_version": FORMAT_VERSION,
        "sweep_name": str(sweep_name),
        "worker": worker_ref,
        "grid_fingerprint": grid_fingerprint(grid),
        "scenario_fingerprint": fingerprint(sweep_fingerprint),
        "package_version": _package_version(),
        "n_cases": len(grid),
        "created_utc": _utc_now(),
    }
    folder = Path(out_dir)
    manifest_path = folder / MANIFEST_FILENAME
    results_path = folder / RESULTS_FILENAME
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"out_dir {str(folder)!r} is a file, not a folder")
    old_manifest = None
    if restart:
        pass  # whatever is there, corrupt or not, is archived under the lock
    elif manifest_path.exists():
        old_manifest = read_manifest(manifest_path)
        problems = _mismatches(old_manifest, manifest)
        if problems:
            raise SweepMismatchError(
                f"{folder} holds a different sweep ({'; '.join(problems)}); rerun with "
                "--restart (restart=True) to archive it and start over, or use another --out"
            )
        read_records(results_path)  # a corrupt results file is refused before any write
    elif results_path.exists():
        raise SweepMismatchError(
            f"{results_path} exists without {MANIFEST_FILENAME}; rerun with --restart "
            "(restart=True) to archive it and start over"
        )
    # A cluster that cannot be reached is refused before the folder is touched.
    ray_connection = connect_ray(ray_address, workers) if executor == "ray" else None

    # ---- the folder: lock, archive, manifest, results log
    try:
        folder.mkdir(parents=True, exist_ok=True)
        lock_fd = os.open(folder / LOCK_FILENAME, os.O_WRONLY | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise SweepError(f"another sweep is running in {folder}") from None
            if restart:
                _archive(folder, outputs)
                old_manifest = None
            if old_manifest is None:
                _atomic_write_text(manifest_path,
                                   json.dumps(manifest, indent=1, sort_keys=True) + "\n")
            else:
                manifest = old_manifest
            log = _ResultsLog(results_path)
            try:
                _drive(grid, worker_ref, log, executor, workers, ray_connection,
                       retry_failed, progress, sweep_name, start_method)
            finally:
                log.close()
        finally:
            os.close(lock_fd)
    finally:
        if ray_connection is not None:
            ray_connection.close()
    return load_results(folder)


def _drive(grid, worker_ref, log, executor, workers, ray_connection, retry_failed, progress,
           sweep_name, start_method) -> None:
    """Submits what is left, records what finishes, reacts to signals."""
    latest = _latest_by_case(log.records)
    grid_ids = {case.case_id for case in grid}
    unknown = set(latest) - grid_ids
    if unknown:
        raise SweepError(f"{log.path} holds cases not in the grid: {sorted(unknown)[:5]}")
    todo = deque(
        case for case in grid
        if case.case_id not in latest or (retry_failed and latest[case.case_id]["status"] != "ok")
    )
    n_failed = sum(1 for r in latest.values() if r["status"] != "ok" and not retry_failed)
    n_done = len(grid) - len(todo)
    stop = _StopFlag()

    from tqdm import tqdm

    bar = tqdm(total=len(grid), initial=n_done, desc=sweep_name, unit="case",
               disable=not progress, dynamic_ncols=True, file=sys.stderr)
    bar.set_postfix(failed=n_failed, refresh=False)
    if not todo:
        bar.close()
        return
    if executor == "serial":
        backend = _SerialBackend(worker_ref, stop)
    elif executor == "process":
        count = min(workers or default_workers(), len(todo))
        backend = _ProcessBackend(worker_ref, count, start_method, stop)
    else:
        backend = _RayBackend(worker_ref, workers, ray_connection)
    try:
        with stop.installed():
            try:
                # Keep one case queued per slot so no worker idles between cases,
                # but no more: a stop waits only for what is in flight.
                window = backend.capacity if executor == "serial" else 2 * backend.capacity
                while (todo and not stop.requested) or backend.in_flight():
                    while todo and not stop.requested and backend.in_flight() < window:
                        backend.submit(todo.popleft())
                    if stop.forced:
                        backend.abort()
                        break
                    for record in backend.wait():
                        log.append(record)
                        if record["status"] != "ok":
                            n_failed += 1
                        bar.update(1)
                        bar.set_postfix(failed=n_failed, refresh=False)
                    if stop.forced:
                        backend.abort()
                        break
            except _AbortCase:
                backend.abort()
    finally:
        bar.close()
        backend.close()
    if stop.requested:
        name = signal.Signals(stop.signal_number).name
        results = load_results(log.path.parent)
        raise SweepInterrupted(
            f"{name}: sweep stopped with {len(results.records)}/{len(grid)} cases recorded in "
            f"{log.path}; rerun the same command to resume (finished cases are not redone)",
            stop.signal_number,
            results,
        )


# --------------------------------------------------------------------------- bisection


def bisect_max_force(
    survives: Callable[[float], bool],
    lo: float,
    hi: float,
    tol: float,
    max_iter: int = 60,
    *,
    check_lo: bool = True,
) -> tuple[float, list[dict]]:
    """The largest push force the robot survives, by bisection at a fixed push duration.

    Assumption (monotonicity): there is a threshold ``f*`` with ``survives(f)``
    True for every ``f <= f*`` and False above: a harder push never makes
    recovery easier. Under it the answer is within ``tol`` below ``f*``.
    Without it (a non-monotone ``survives``) the result is still a genuine
    transition: ``survives(value)`` was True and ``survives(b)`` False for the
    bracket end ``b`` with ``b - value <= tol`` (unless ``max_iter`` ran out),
    but not necessarily the largest one.

    Args:
        survives: runs one push of the given force (newtons) and says whether
            the robot recovered.
        lo: a force in newtons that is survived (``check_lo`` tests it).
        hi: the search ceiling in newtons, > lo.
        tol: the bracket width in newtons at which to stop, > 0.
        max_iter: the most bisection steps (evaluations between lo and hi).
        check_lo: evaluate ``survives(lo)``; pass False when ``lo`` is known to
            be survived (e.g. no push at all) to save one simulation.

    Returns:
        (value, history): ``value`` is the largest force in newtons known to be
        survived, which is ``hi`` itself when ``hi`` is survived (then the true
        maximum is censored at ``hi``: no False in the history). ``history``
        lists every evaluation in order as ``{"force_n", "survived"}``.

    Raises:
        ConfigError: invalid bounds or tolerances.
        SweepError: ``survives(lo)`` is False: the maximum is below the range.
    """
    lo = require_finite_scalar("lo", lo)
    hi = require_finite_scalar("hi", hi)
    tol = require_positive("tol", tol)
    max_iter = require_positive_int("max_iter", max_iter)
    if not hi > lo:
        raise ConfigError(f"hi={hi!r} must be > lo={lo!r}")
    history: list[dict] = []

    def evaluate(force: float) -> bool:
        survived = bool(survives(force))
        history.append({"force_n": float(force), "survived": survived})
        return survived

    if check_lo and not evaluate(lo):
        raise SweepError(f"survives(lo={lo!r}) is False: the maximum force is below the range")
    if evaluate(hi):
        return hi, history
    for _ in range(max_iter):
        if hi - lo <= tol:
            break
        middle = 0.5 * (lo + hi)
        if evaluate(middle):
            lo = middle
        else:
            hi = middle
    return lo, history


def bisection_steps(lo: float, hi: float, tol: float) -> int:
    """Bisection steps after which the bracket [lo, hi] is at most ``tol`` wide."""
    width = require_finite_scalar("hi - lo", hi - lo)
    return max(0, math.ceil(math.log2(width / require_positive("tol", tol))))


# --------------------------------------------------------------------------- CLI plumbing


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds --executor, --workers, --ray-address, --restart, --retry-failed, --no-progress."""
    group = parser.add_argument_group("sweep execution")
    group.add_argument(
        "--executor", choices=EXECUTORS, default="process",
        help="serial; process pool on all cores (default); ray (needs the 'cluster' extra)",
    )
    from drake_handmpc.validation import positive_int_arg

    group.add_argument(
        "--workers", type=positive_int_arg, default=None,
        help="parallel cases (default: all cores; with ray: all CPUs of the cluster)",
    )
    group.add_argument(
        "--ray-address", default=None, metavar="ADDR",
        help="an existing Ray cluster, e.g. ray://head:10001 or auto (implies --executor ray); "
             "default: a local Ray",
    )
    group.add_argument(
        "--restart", action="store_true",
        help="archive the sweep found in --out (into previous/) and start over",
    )
    group.add_argument(
        "--retry-failed", action="store_true",
        help="on resume, rerun the cases recorded as failed (default: keep them failed)",
    )
    group.add_argument("--no-progress", action="store_true", help="no progress bar")


def sweep_kwargs_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The ``run_sweep`` keyword arguments the :func:`add_executor_arguments` flags give.

    Raises:
        ConfigError: ``--workers`` is not a positive integer.
    """
    executor = args.executor
    if args.ray_address:
        executor = "ray"
    workers = args.workers
    if workers is not None:
        workers = require_positive_int("--workers", workers)
        if executor == "serial":
            raise ConfigError(f"--workers {workers!r} is not used by --executor serial (one "
                              "case at a time); drop it or use --executor process")
    if args.restart and args.retry_failed:
        raise ConfigError("--retry-failed has nothing to retry with --restart (every case "
                          "runs again); use one of them")
    return {
        "executor": executor,
        "workers": workers,
        "ray_address": args.ray_address or None,
        "restart": bool(args.restart),
        "retry_failed": bool(args.retry_failed),
        "progress": not args.no_progress,
    }


def run_sweep_cli(
    cases: Iterable, worker, out_dir, args: argparse.Namespace, **kwargs
) -> tuple[SweepResults | None, int]:
    """``run_sweep`` for a CLI ``run(args)``: prints why it stopped, gives an exit code.

    Returns:
        (results, 0) on success; (None, code) after printing the reason to
        stderr: 128 + the signal number when interrupted, 2 for a refused run
        (mismatched or corrupt folder, unreachable Ray, bad arguments), printed
        as the command line's one error line.
    """
    from drake_handmpc.cli import report_error

    try:
        results = run_sweep(cases, worker, out_dir, **sweep_kwargs_from_args(args), **kwargs)
    except SweepInterrupted as stopped:
        print(f"interrupted: {stopped}", file=sys.stderr)
        return None, 128 + int(stopped.signal_number)
    except (SweepError, ConfigError) as error:
        return None, report_error(args, error)
    return results, 0
