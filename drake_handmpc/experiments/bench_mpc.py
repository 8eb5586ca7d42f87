"""Stage-1 MPC solve times: daqp against Drake's OSQP on the same QP sequence.

``drake-handmpc bench-mpc`` runs a closed loop of the MPC on the reduced LIPM
plant (walking in place with a moderate forward push, by default 10 s, i.e.
101 solves), records every solve's inputs, then re-solves that same sequence
with each back end ``--repeats`` times and prints the median and p90 solve
time side by side (wall time of the back end call: the vector update plus the
solve). It also reports how far apart the two back ends' plans are. Results go
to ``--out DIR/results.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import numpy as np

from drake_handmpc.core.config import MpcConfig, PushConfig
from drake_handmpc.walking.lipm_mpc import WalkingMpc
from drake_handmpc.walking.plan import Footholds, WalkingPlan


def solve_inputs_of(plan: WalkingPlan) -> dict:
    """The arguments of :meth:`WalkingMpc.solve` that produced ``plan``."""
    if plan.stance_side == "left":
        footholds = Footholds(plan.stance_position_xy.copy(), plan.other_foot_position_xy.copy())
    else:
        footholds = Footholds(plan.other_foot_position_xy.copy(), plan.stance_position_xy.copy())
    return {
        "time_s": plan.start_time_s,
        "com_state": plan.initial_com_state[:, :2].copy(),
        "footholds": footholds,
        "reach_delay_steps": plan.reach_delay_steps,
    }


DEFAULT_PUSH_FORCE_N = 100.0
"""The default forward push of the benchmark, N (at 2.7 s for 0.1 s)."""


def benchmark(duration_s: float = 10.0, repeats: int = 5, push_force_n: float = 100.0,
              progress: bool = False) -> dict:
    """Times both back ends on the QP sequence of one closed loop.

    Returns:
        dict: per solver ``median_ms``, ``p90_ms``, ``mean_ms``, ``max_ms``,
        ``failures``; ``solves``, ``repeats``, and the largest plan differences
        between the back ends (``max_zmp_difference_m``,
        ``max_footstep_difference_m``, ``max_com_difference_m``).
    """
    from drake_handmpc.experiments.lipm_walk import run_lipm_walk

    push = PushConfig(force_n=push_force_n, start_s=2.7, duration_s=0.1, direction=[1.0, 0.0])
    loop = run_lipm_walk(duration_s=duration_s, push=push, mpc=MpcConfig(solver="daqp"))
    sequence = [solve_inputs_of(plan) for plan in loop["plans"] if not plan.failed]
    solvers = {name: WalkingMpc(mpc=MpcConfig(solver=name)) for name in ("daqp", "osqp")}
    times = {name: [] for name in solvers}
    failures = {name: 0 for name in solvers}
    last_plans = {name: [] for name in solvers}
    rounds = range(repeats)
    if progress:
        from tqdm import tqdm

        rounds = tqdm(rounds, desc="bench-mpc", unit="round", leave=False)
    for round_index in rounds:
        for name, mpc in solvers.items():
            for inputs in sequence:
                plan = mpc.solve(**inputs)
                times[name].append(plan.solve_time_s * 1e3)
                if round_index == repeats - 1:
                    failures[name] += int(plan.failed)
                    last_plans[name].append(plan)
    results = {
        "solves": len(sequence),
        "repeats": int(repeats),
        "duration_s": float(duration_s),
        "push_force_n": float(push_force_n),
        "num_variables": solvers["daqp"].num_variables,
        "machine": platform.platform(),
    }
    for name in solvers:
        samples = np.asarray(times[name])
        results[name] = {
            "median_ms": float(np.median(samples)),
            "p90_ms": float(np.percentile(samples, 90)),
            "mean_ms": float(np.mean(samples)),
            "max_ms": float(np.max(samples)),
            "failures": failures[name],
        }
    zmp, steps, com = 0.0, 0.0, 0.0
    for a, b in zip(last_plans["daqp"], last_plans["osqp"], strict=True):
        zmp = max(zmp, float(np.max(np.abs(a.zmp - b.zmp))))
        com = max(com, float(np.max(np.abs(a.com_position - b.com_position))))
        for sa, sb in zip(a.footsteps, b.footsteps, strict=True):
            steps = max(steps, float(np.max(np.abs(sa.position_xy - sb.position_xy))))
    results["max_zmp_difference_m"] = zmp
    results["max_com_difference_m"] = com
    results["max_footstep_difference_m"] = steps
    return results


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.core.validation import (
        nonnegative_float_arg,
        positive_float_arg,
        positive_int_arg,
    )

    parser.add_argument("--duration", type=positive_float_arg, default=10.0,
                        help="closed-loop time, s")
    parser.add_argument("--repeats", type=positive_int_arg, default=5,
                        help="times each back end re-solves the whole sequence (>= 1)")
    parser.add_argument("--push-force", type=nonnegative_float_arg, default=None,
                        help="forward push at 2.7 s for 0.1 s, N (0: none; default 100 N "
                             "when --duration reaches past the push, else none)")
    parser.add_argument("--out", type=Path, default=Path("out/bench_mpc"))
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args) -> int:
    from drake_handmpc.core.validation import check_push_window

    if args.push_force is None:  # the default push, when the run reaches its end
        args.push_force = DEFAULT_PUSH_FORCE_N if args.duration >= 2.8 else 0.0
    check_push_window(args.push_force, 2.7, 0.1, args.duration,
                      names=("the push at", "its", "--duration"))
    results = benchmark(duration_s=args.duration, repeats=args.repeats,
                        push_force_n=args.push_force, progress=not args.no_progress)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "results.json", "w") as stream:
        json.dump(results, stream, indent=2)
    print(f"Stage-1 MPC, {results['num_variables']} variables, {results['solves']} solves "
          f"x {results['repeats']} repeats")
    print(f"{'solver':<8}{'median ms':>12}{'p90 ms':>10}{'max ms':>10}{'failures':>10}")
    for name in ("daqp", "osqp"):
        row = results[name]
        print(f"{name:<8}{row['median_ms']:>12.3f}{row['p90_ms']:>10.3f}{row['max_ms']:>10.3f}"
              f"{row['failures']:>10d}")
    print(f"plans differ by at most {results['max_zmp_difference_m']:.2e} m (ZMP), "
          f"{results['max_footstep_difference_m']:.2e} m (footsteps)")
    print(f"wrote {args.out / 'results.json'}")
    return 0
