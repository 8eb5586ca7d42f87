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
    :func:`~drake_handmpc.sweeps.results.write_derived`: a temporary file
    renamed over the old one, while holding the folder's lock, so no
    half-written or stale-beside-new file is ever seen.

Memory
    A case's worker builds Drake diagrams and returns plain data; the Python
    systems it built are released when it returns
    (:mod:`drake_handmpc.core.lifetime`), so a long serial sweep keeps a flat memory.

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
import fcntl
import json
import os
import signal
import sys
from collections import deque
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_positive_int
from drake_handmpc.sweeps.cases import (
    SweepError,
    SweepInterrupted,
    SweepMismatchError,
    fingerprint,
    grid_fingerprint,
    normalize_cases,
    worker_reference,
)
from drake_handmpc.sweeps.executors import (
    EXECUTORS,
    _AbortCase,
    _ProcessBackend,
    _RayBackend,
    _SerialBackend,
    _StopFlag,
    _utc_now,
    connect_ray,
    default_workers,
    import_ray,
)
from drake_handmpc.sweeps.results import (
    FORMAT_VERSION,
    LOCK_FILENAME,
    MANIFEST_FILENAME,
    RESULTS_FILENAME,
    SweepResults,
    _archive,
    _atomic_write_text,
    _latest_by_case,
    _mismatches,
    _ResultsLog,
    load_results,
    read_manifest,
    read_records,
)


def _package_version() -> str:
    from drake_handmpc import __version__

    return __version__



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

# --------------------------------------------------------------------------- CLI plumbing

def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """Adds --executor, --workers, --ray-address, --restart, --retry-failed, --no-progress."""
    group = parser.add_argument_group("sweep execution")
    group.add_argument(
        "--executor", choices=EXECUTORS, default="process",
        help="serial; process pool on all cores (default); ray (needs the 'cluster' extra)",
    )
    from drake_handmpc.core.validation import positive_int_arg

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
    from drake_handmpc.core.errors import report_error

    try:
        results = run_sweep(cases, worker, out_dir, **sweep_kwargs_from_args(args), **kwargs)
    except SweepInterrupted as stopped:
        print(f"interrupted: {stopped}", file=sys.stderr)
        return None, 128 + int(stopped.signal_number)
    except (SweepError, ConfigError) as error:
        return None, report_error(args, error)
    return results, 0
