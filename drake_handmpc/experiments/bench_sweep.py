"""Sweep executors compared: cases per second for serial, process pool and local Ray.

Every executor runs the same grid of real, compute-bound cases through the
sweep runner: a Drake closed loop (the LIPM under a 1 kHz capture-point ZMP
controller) pushed at a bisected force, about 10 simulations and 0.2-0.5 s per
case (:func:`drake_handmpc.sweeps.workers.capture_point_push`).
Each run starts from an empty folder (``restart``). ``startup_s`` is a one-time
cost measured apart: for ``ray``, ``ray.init`` of the local Ray (paid once per
session, not in the runs' wall time: the Ray workers then persist across
repeats); for ``process``, a fresh spawn pool importing pydrake in every worker
(paid again by every run, so included in its wall time). Writes
``results.json`` and ``cases_per_second.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_positive_int
from drake_handmpc.sweeps import (
    EXECUTORS,
    ExecutorUnavailableError,
    connect_ray,
    default_workers,
    import_ray,
    run_sweep,
    save_figure,
    write_derived,
)

WORKER = "drake_handmpc.sweeps.workers:capture_point_push"


def bench_grid(n_cases: int) -> list[dict]:
    """``n_cases`` push cases: support half-widths x push durations (0.2-0.5 s each).

    Args:
        n_cases: grid size, >= 1.
    """
    n_cases = require_positive_int("n_cases", n_cases)
    widths = np.linspace(0.06, 0.12, 4)
    durations = np.linspace(0.05, 0.2, max(1, -(-n_cases // 4)))
    grid = [
        {"support_half_width_m": round(float(a), 4), "push_duration_s": round(float(T), 4),
         "force_tol_n": 1.0}
        for T in durations for a in widths
    ]
    return grid[:n_cases]


def _percentile(values, q):
    return float(np.percentile(np.asarray(values, dtype=float), q))


def _process_pool_startup(workers: int) -> float:
    """Seconds for a fresh spawn pool to start and import pydrake in every worker."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    start = time.perf_counter()
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        # One task per worker, each blocking until all have started, would be
        # exact; importing is slow enough that the tasks spread over the workers.
        list(pool.map(_warm, range(workers)))
    return time.perf_counter() - start


def _warm(index: int) -> int:
    from drake_handmpc.sweeps.workers import import_pydrake

    import_pydrake({})
    return index


def bench_executor(executor: str, grid: list[dict], out_dir: Path, repeats: int,
                   workers: int | None, ray_address: str | None, progress: bool) -> dict:
    """Runs the grid ``repeats`` times on one executor; returns timings and outcomes.

    Raises:
        ExecutorUnavailableError: ``executor == "ray"`` and Ray is not installed.
    """
    startup_s = 0.0
    ray = None
    if executor == "ray":
        ray = import_ray()
        start = time.perf_counter()
        options = dict(include_dashboard=False, log_to_driver=False, logging_level="ERROR")
        if ray_address:
            ray.init(address=ray_address, **options)
        else:
            ray.init(num_cpus=workers or default_workers(), **options)
        startup_s = time.perf_counter() - start
    if executor == "process":
        startup_s = _process_pool_startup(workers or default_workers())
    walls, outcomes, durations = [], None, []
    try:
        for _ in range(repeats):
            start = time.perf_counter()
            results = run_sweep(
                grid, WORKER, out_dir / executor, executor=executor,
                workers=None if executor == "serial" else workers,
                ray_address=None, restart=True, progress=progress,
                sweep_name=f"bench-sweep-{executor}",
            )
            walls.append(time.perf_counter() - start)
            outcomes = results.outcomes()
            durations.extend(record["duration_s"] for record in results.records)
            if results.failed:
                raise ConfigError(f"bench case failed: {results.failed[0]['error']}")
    finally:
        if ray is not None:
            ray.shutdown()
    rates = [len(grid) / wall for wall in walls]
    return {
        "status": "ok",
        "wall_s": walls,
        "cases_per_s": rates,
        "cases_per_s_median": statistics.median(rates),
        "cases_per_s_p90": _percentile(rates, 90),
        "startup_s": startup_s,
        "case_duration_s_median": statistics.median(durations),
        "case_duration_s_p90": _percentile(durations, 90),
        "outcomes": outcomes,
    }


def run_benchmark(executors, n_cases: int, repeats: int, out_dir, workers=None,
                  ray_address=None, progress=True) -> dict:
    """Benchmarks each executor on the same grid; returns the document for results.json."""
    grid = bench_grid(n_cases)
    repeats = require_positive_int("repeats", repeats)
    if workers is not None:
        workers = require_positive_int("workers", workers)
    for executor in executors:
        if executor not in EXECUTORS:
            raise ConfigError(f"executor={executor!r} must be one of {EXECUTORS}")
    out_dir = Path(out_dir)
    rows = {}
    for executor in executors:
        try:
            rows[executor] = bench_executor(executor, grid, out_dir, repeats, workers,
                                            ray_address, progress)
        except ExecutorUnavailableError:
            rows[executor] = {"status": "skipped: ray not installed"}
    measured = [row for row in rows.values() if row["status"] == "ok"]
    reference = measured[0]["outcomes"] if measured else None
    serial = rows.get("serial", {}).get("cases_per_s_median")
    for row in measured:
        row["identical_to_first"] = row["outcomes"] == reference
        row["speedup_vs_serial"] = row["cases_per_s_median"] / serial if serial else None
    return {
        "n_cases": len(grid),
        "repeats": repeats,
        "workers": workers or default_workers(),
        "worker": WORKER,
        "executors": {
            name: {k: v for k, v in row.items() if k != "outcomes"} for name, row in rows.items()
        },
        "outcomes": reference,
    }


def format_table(document: dict) -> str:
    """The printed table: one row per executor."""
    lines = [
        f"{document['n_cases']} cases x {document['repeats']} repeats, "
        f"{document['workers']} workers, worker {document['worker']}",
        f"{'executor':<9} {'cases/s med':>11} {'p90':>7} {'speedup':>8} {'startup s':>9} "
        f"{'case s med':>10} {'identical':>9}",
    ]
    for name, row in document["executors"].items():
        if row["status"] != "ok":
            lines.append(f"{name:<9} {row['status']}")
            continue
        speedup = row["speedup_vs_serial"]
        identical = "yes" if row["identical_to_first"] else "NO"
        lines.append(
            f"{name:<9} {row['cases_per_s_median']:>11.2f} {row['cases_per_s_p90']:>7.2f} "
            f"{'-' if speedup is None else f'{speedup:.2f}x':>8} {row['startup_s']:>9.2f} "
            f"{row['case_duration_s_median']:>10.3f} {identical:>9}"
        )
    return "\n".join(lines)


def plot(document: dict, path: Path) -> None:
    """Bar chart of the median cases per second (p90 as a tick) per executor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(document["executors"])
    figure, axes = plt.subplots(figsize=(5.5, 3.5))
    for i, name in enumerate(names):
        row = document["executors"][name]
        if row["status"] != "ok":
            axes.text(i, 0.02, row["status"].replace(": ", ":\n"), ha="center", va="bottom",
                      fontsize=8, transform=axes.get_xaxis_transform())
            continue
        axes.bar(i, row["cases_per_s_median"], color="C0")
        axes.plot([i - 0.3, i + 0.3], [row["cases_per_s_p90"]] * 2, color="k", lw=1)
    axes.set_xticks(range(len(names)), names)
    axes.set_ylabel("cases per second (median; line: p90)")
    axes.set_title(f"{document['n_cases']} Drake push cases, {document['workers']} workers")
    figure.tight_layout()
    save_figure(figure, path, dpi=120)
    plt.close(figure)


DEFAULT_N_CASES = 16
DEFAULT_REPEATS = 3
DEFAULT_MEMORY_DURATION_S = 1.0
EXECUTOR_FLAGS = ("--executors", "--n-cases", "--repeats", "--workers", "--ray-address")
"""The flags of the executor benchmark, refused with ``--memory-cases``."""
MEMORY_WORKER = "drake_handmpc.sweeps.workers:reduced_plant_push"
MEMORY_CHECKPOINT = 10
"""The memory benchmark reports the growth from this case to the last one."""


def memory_benchmark(n_cases: int, duration_s: float, out_dir, progress: bool = True) -> dict:
    """A serial sweep of ``n_cases`` reduced-plant runs (``duration_s`` simulated seconds
    each) in this process; returns the resident memory at the start of every case.

    The document: ``rss_mb`` (n_cases,) in MiB, in the order the cases ran;
    ``rss_mb_at_checkpoint`` (case ``MEMORY_CHECKPOINT``), ``rss_mb_at_last``, their
    difference ``growth_mb`` and ``growth_per_case_mb``.
    """
    n_cases = require_positive_int("--memory-cases", n_cases)
    if n_cases <= MEMORY_CHECKPOINT:
        raise ConfigError(f"--memory-cases {n_cases!r} must be > {MEMORY_CHECKPOINT} (the "
                          "growth is reported from that case on)")
    grid = [{"duration_s": float(duration_s), "force_n": 60.0, "case": index}
            for index in range(n_cases)]
    start = time.perf_counter()
    results = run_sweep(grid, MEMORY_WORKER, Path(out_dir) / "memory", executor="serial",
                        restart=True, progress=progress, sweep_name="bench-sweep-memory")
    wall = time.perf_counter() - start
    if results.failed:
        raise ConfigError(f"memory case failed: {results.failed[0]['error']}")
    ordered = sorted(results.records, key=lambda record: record["case"]["case"])
    rss = [record["result"]["rss_mb_at_start"] for record in ordered]
    at_checkpoint, at_last = rss[MEMORY_CHECKPOINT - 1], rss[-1]
    return {
        "n_cases": n_cases,
        "duration_s": float(duration_s),
        "worker": MEMORY_WORKER,
        "executor": "serial",
        "wall_s": wall,
        "rss_mb": rss,
        "checkpoint_case": MEMORY_CHECKPOINT,
        "rss_mb_at_checkpoint": at_checkpoint,
        "rss_mb_at_last": at_last,
        "growth_mb": at_last - at_checkpoint,
        "growth_per_case_mb": (at_last - at_checkpoint) / (n_cases - MEMORY_CHECKPOINT),
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.core.validation import positive_float_arg, positive_int_arg

    parser.add_argument("--out", default="out/bench_sweep", help="output folder")
    parser.add_argument("--executors", default=None,
                        help="comma-separated subset of serial,process,ray (default all)")
    parser.add_argument("--n-cases", type=positive_int_arg, default=None,
                        help=f"grid size (default {DEFAULT_N_CASES})")
    parser.add_argument("--repeats", type=positive_int_arg, default=None,
                        help=f"runs per executor (default {DEFAULT_REPEATS})")
    parser.add_argument("--workers", type=positive_int_arg, default=None,
                        help="pool / local Ray size (default: all cores)")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="benchmark an existing Ray cluster instead of a local Ray")
    parser.add_argument("--memory-cases", type=positive_int_arg, default=None, metavar="N",
                        help="instead of the executors, measure the resident memory of a "
                             "serial sweep of N reduced-plant runs (e.g. 100); prints it at "
                             f"case {MEMORY_CHECKPOINT} and case N and writes memory.json "
                             "(the executor flags are then refused)")
    parser.add_argument("--memory-duration", type=positive_float_arg, default=None,
                        metavar="S", help="simulated seconds per memory case (default "
                                          f"{DEFAULT_MEMORY_DURATION_S:g})")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    if args.memory_cases is not None:
        for flag in EXECUTOR_FLAGS:
            value = getattr(args, flag.removeprefix("--").replace("-", "_"))
            if value is not None:
                raise ConfigError(f"{flag} {value!r} has no effect with --memory-cases (a "
                                  "serial sweep in this process)")
    elif args.memory_duration is not None:
        raise ConfigError(f"--memory-duration {args.memory_duration!r} is only used with "
                          "--memory-cases")
    args.executors = ",".join(EXECUTORS) if args.executors is None else args.executors
    args.n_cases = DEFAULT_N_CASES if args.n_cases is None else args.n_cases
    args.repeats = DEFAULT_REPEATS if args.repeats is None else args.repeats
    args.memory_duration = (DEFAULT_MEMORY_DURATION_S if args.memory_duration is None
                            else args.memory_duration)
    executors = [name.strip() for name in args.executors.split(",") if name.strip()]
    unknown = [name for name in executors if name not in EXECUTORS]
    if unknown or not executors or len(set(executors)) != len(executors):
        raise ConfigError(f"--executors {args.executors!r} must be a comma-separated subset "
                          f"of {','.join(EXECUTORS)}, each once")
    if args.ray_address and "ray" not in executors:
        raise ConfigError(f"--ray-address {args.ray_address!r} is only used with --executors "
                          "including ray")
    if args.memory_cases is not None and args.memory_cases <= MEMORY_CHECKPOINT:
        raise ConfigError(f"--memory-cases {args.memory_cases!r} must be > "
                          f"{MEMORY_CHECKPOINT} (the growth is reported from that case on)")
    if args.ray_address:  # an unreachable cluster is refused before anything is written
        connect_ray(args.ray_address, args.workers).close()
    out_dir = Path(args.out)
    if args.memory_cases is not None:
        memory = memory_benchmark(args.memory_cases, args.memory_duration, out_dir,
                                  progress=not args.no_progress)
        text = json.dumps(memory, indent=1) + "\n"
        write_derived(out_dir / "memory.json", lambda path: path.write_text(text))
        print(f"serial sweep of {memory['n_cases']} reduced-plant runs "
              f"({memory['duration_s']:g} s simulated each, {memory['wall_s']:.0f} s wall): "
              f"resident memory {memory['rss_mb_at_checkpoint']:.1f} MiB at case "
              f"{MEMORY_CHECKPOINT}, {memory['rss_mb_at_last']:.1f} MiB at case "
              f"{memory['n_cases']}: growth {memory['growth_mb']:.1f} MiB "
              f"({memory['growth_per_case_mb']:.2f} MiB per case)")
        print(f"-> {out_dir / 'memory.json'}")
        return 0
    document = run_benchmark(executors, args.n_cases, args.repeats, out_dir,
                             workers=args.workers, ray_address=args.ray_address,
                             progress=not args.no_progress)
    out_dir.mkdir(parents=True, exist_ok=True)
    text = json.dumps(document, indent=1) + "\n"
    write_derived(out_dir / "results.json", lambda path: path.write_text(text))
    plot(document, out_dir / "cases_per_second.png")
    print(format_table(document))
    print(f"-> {out_dir / 'results.json'}, {out_dir / 'cases_per_second.png'}")
    return 0
