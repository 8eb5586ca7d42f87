"""Where a sweep's cases run: in this process, a process pool, or Ray.

Each backend takes cases and hands back the records its workers returned; only
the driver writes files. :func:`execute_case` is the wrapper every backend runs
a case through (it records any exception as a failed case).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import multiprocessing
import os
import signal
import socket
import threading
import time
import traceback
from collections import deque
from collections.abc import Mapping
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from concurrent.futures.process import BrokenProcessPool
from datetime import datetime, timezone
from typing import Any

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.sweeps.cases import (
    ExecutorUnavailableError,
    SweepCase,
    SweepError,
    canonical_json,
    resolve_worker,
)

EXECUTORS = ("serial", "process", "ray")
"""The executor names ``run_sweep`` and ``--executor`` accept."""

RAY_INSTALL_HINT = (
    'pip install "drake_handmpc[cluster]" (from a checkout: pip install ".[cluster]")'
)

# How long the driver blocks waiting for a result before it looks at the
# signal flags again, in seconds.
_POLL_S = 0.2

class _AbortCase(BaseException):
    """Raised by the second signal inside a case run in-process (serial executor).

    A BaseException so that the case wrapper, which records every ``Exception``
    as a failed case, lets it through.
    """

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
    (see :mod:`drake_handmpc.core.lifetime`), so a long sweep keeps a flat memory."""
    from drake_handmpc.core.lifetime import releasing_new_systems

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

def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1
