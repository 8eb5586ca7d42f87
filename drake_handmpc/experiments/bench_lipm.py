"""Wall time of the reduced closed loop against simulated time: ``lipm-push`` timed.

Runs the default ``lipm-push`` case (push 135 N for 0.1 s at 1.7 s, hand enabled) for
``--duration`` simulated seconds, ``--repeats`` times, and prints the median wall time, the
median CPU time of the run's process and the real-time factor (simulated seconds per wall
second). The CPU time is what the run itself used: on a machine shared with other work it
moves much less than the wall time does. ``--against DIR`` also runs the same case from
another checkout of the package (``DIR`` holds its ``drake_handmpc``), in a child Python
whose import path starts at ``DIR``, alternating the two so that both see the same machine
load, and prints them side by side, how many times faster this tree is (the ratio of the
medians), and the largest difference of the logged CoM positions (m) and velocities
(m/s). Writes ``results.json`` into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from drake_handmpc.core.errors import ConfigError

_CHILD = """
import json, sys, time
import numpy as np
# The reduced loop of this checkout, or of an older one the benchmark compares against
# (before the one closed loop of both plants, before the package's layout by role, and
# before the loop took a Scenario).
com = lambda result: result["log"]["com_state"]
try:
    from drake_handmpc.running.reduced_loop import lipm_push_scenario
    scenario = lipm_push_scenario(duration_s=float(sys.argv[1]))
    try:
        from drake_handmpc.running.reduced_loop import run_lipm_push
        run = lambda: run_lipm_push(scenario)
    except ImportError:
        from drake_handmpc.running.closed_loop import run_closed_loop
        run = lambda: run_closed_loop(scenario)
        com = lambda result: result["log"].com
except ImportError:
    from drake_handmpc.reduced_loop import run_lipm_push
    try:
        from drake_handmpc.reduced_loop import lipm_push_scenario
        scenario = lipm_push_scenario(duration_s=float(sys.argv[1]))
        run = lambda: run_lipm_push(scenario)
    except ImportError:
        run = lambda: run_lipm_push(duration_s=float(sys.argv[1]))
start, cpu_start = time.perf_counter(), time.process_time()
result = run()
wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
np.save(sys.argv[2], com(result))
import drake_handmpc
print(json.dumps({"wall_s": wall, "cpu_s": cpu, "sim_s": result["summary"]["sim_time_s"],
                  "package": drake_handmpc.__file__}))
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.core.validation import positive_float_arg, positive_int_arg

    parser.add_argument("--duration", type=positive_float_arg, default=6.0,
                        help="simulated time per run, s")
    parser.add_argument("--repeats", type=positive_int_arg, default=3)
    parser.add_argument("--against", type=Path, default=None,
                        help="another checkout of the package to time beside this one")
    parser.add_argument("--out", type=Path, default=Path("out/bench_lipm"))
    parser.add_argument("--no-progress", action="store_true",
                        help="do not print each run's line as it finishes (the table only)")


def _run_child(tree: Path | None, duration_s: float, log_path: Path) -> dict:
    root = str(tree if tree is not None else Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")])
    # Run in the tree's folder: ``python -c`` puts the working folder first on the path.
    done = subprocess.run([sys.executable, "-c", _CHILD, str(duration_s), str(log_path)],
                          env=env, cwd=root, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise ConfigError(f"the timed run failed in {tree or 'this tree'}: "
                          f"{done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def run(args) -> int:
    from drake_handmpc.running import run_folder

    if args.against is not None and not (args.against / "drake_handmpc").is_dir():
        raise ConfigError(f"--against {str(args.against)!r} holds no drake_handmpc package")
    run_folder.start_run(args)
    trees = {"this tree": None}
    if args.against is not None:
        trees[f"against {args.against}"] = args.against.resolve()
    times = {name: [] for name in trees}
    logs = {}
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        for repeat in range(args.repeats):
            for name, tree in trees.items():
                path = Path(scratch) / f"{len(logs)}.npy"
                measured = _run_child(tree, args.duration, path)
                times[name].append(measured)
                logs.setdefault(name, np.load(path))
                if not args.no_progress:
                    print(f"[{repeat + 1}/{args.repeats}] {name} ({measured['package']}): "
                          f"{measured['wall_s']:.2f} s wall, {measured['cpu_s']:.2f} s CPU "
                          f"for {measured['sim_s']:.2f} s simulated", flush=True)
    rows = {}
    for name, samples in times.items():
        wall = statistics.median(s["wall_s"] for s in samples)
        # An older child may not report CPU time: None then.
        cpu = (statistics.median(s["cpu_s"] for s in samples)
               if all("cpu_s" in s for s in samples) else None)
        simulated = samples[0]["sim_s"]
        rows[name] = {"wall_s_median": wall, "cpu_s_median": cpu, "sim_s": simulated,
                      "real_time_factor": simulated / wall,
                      "wall_s": [s["wall_s"] for s in samples],
                      "cpu_s": [s.get("cpu_s") for s in samples]}
    print(f"{'tree':<40} {'sim (s)':>8} {'wall (s)':>9} {'CPU (s)':>8} {'x real time':>12}")
    for name, row in rows.items():
        cpu = "-" if row["cpu_s_median"] is None else f"{row['cpu_s_median']:.2f}"
        print(f"{name:<40} {row['sim_s']:>8.2f} {row['wall_s_median']:>9.2f} {cpu:>8} "
              f"{row['real_time_factor']:>12.2f}")
    results = {"duration_s": args.duration, "repeats": args.repeats, "trees": rows,
               "bench_wall_time_s": time.perf_counter() - start}
    if len(rows) == 2:
        this, other = rows.values()
        results["speedup_wall"] = other["wall_s_median"] / this["wall_s_median"]
        results["speedup_cpu"] = (other["cpu_s_median"] / this["cpu_s_median"]
                                  if this["cpu_s_median"] and other["cpu_s_median"] else None)
        cpu_ratio = ("" if results["speedup_cpu"] is None
                     else f", {results['speedup_cpu']:.2f}x in CPU time")
        print(f"this tree is {results['speedup_wall']:.2f}x faster in wall time{cpu_ratio} "
              "(ratio of the medians)")
    if len(logs) == 2:
        first, second = logs.values()
        if first.shape == second.shape:
            # com_state: position xyz (m), then velocity xyz (m/s).
            results["max_com_difference_m"] = float(np.max(np.abs(first[:, :3] - second[:, :3])))
            results["max_com_velocity_difference_mps"] = float(
                np.max(np.abs(first[:, 3:] - second[:, 3:])))
            print(f"largest CoM difference between the trees: "
                  f"{results['max_com_difference_m']:.3g} m "
                  f"({results['max_com_velocity_difference_mps']:.3g} m/s in velocity)")
        else:
            results["max_com_difference_m"] = None
            print(f"the trees' logs differ in length: {first.shape} vs {second.shape}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    run_folder.write_run_json(out, args, seed=None, exit_code=run_folder.EXIT_OK)
    return run_folder.EXIT_OK
