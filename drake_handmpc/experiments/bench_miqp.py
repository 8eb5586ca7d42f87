"""Solve times of the contact-location MIQP back ends beside the paper's Table I.

Grid: Delta Z steps K in {4, 8, 16} x candidates N_c in {5, 10, 20, 40}. For
every cell, ``--instances`` seeded random instances (:func:`random_instance`:
candidates on a wall 0.4-0.6 m ahead, |y| <= 0.6 m, z in [0.7, 1.4] m, each
frame tilted by roll-pitch-yaw angles drawn from N(0, 0.3 rad), mu
uniform in [0.2, 1], f_n_max uniform in [60, 300] N; a push toward the wall
asking for Delta Z_x = -A ramp(0.4 .. 1), A uniform in [0, 0.05] m, and
Delta Z_y = B ramp, B uniform in [-0.02, 0.02] m; CoM drifting 0.1 m forward at
0.78 m height with accelerations uniform in [-1, 2] x [-0.5, 0.5] m/s^2).

The formulation is QP1 (the paper's Table I) unless ``--formulation qp2``.
Back ends timed per instance (wall and CPU time of :func:`plan_contact`, which
includes input validation):

- ``enumerate``: candidates pre-stacked once (what a 10 Hz planner holds),
  ``--repeats`` calls;
- ``enumerate_list``: the same from a Python list of candidates (restacked on
  every call);
- ``branch_and_bound``: the package's best-first branch-and-bound (bounds for
  every leaf, then OSQP solves through Drake of the leaves the bounds do not
  prune; its leaf program is built once per process), program data built per
  call, ``--bnb-repeats`` calls; the mean number of leaves it solved is printed;
- ``gurobi``: gurobipy where the size-limited license accepts the model
  (<= 200 variables), ``--bnb-repeats`` calls; the wall time includes creating
  the Gurobi environment, the model's own ``Runtime`` is reported separately.

Per back end and cell the bench counts separately: ``own`` answers (the back
end's own status: "exact", "bnb_optimal", "gurobi_optimal"), ``fallbacks``
(a status naming a fallback), ``incomplete`` (any other status, e.g. a node
limit or an unsolved node), ``raises`` (an exception out of plan_contact) and
``skipped`` (the license size). Times and the agreement with enumerate (same
cost to 1e-4 relative plus 1e-9 N^2, or both without a choice) are over own
answers only.

Only instances with at least one feasible candidate are timed (redrawn until
enumerate finds one): an infeasible instance returns before any MIQP is built.

Also the in-contact single-candidate QP1 (the paper's 0.11 ms), both through
:class:`~drake_handmpc.contact_force.Qp1ContactForce` (the 1 kHz path) and the
validated :func:`~drake_handmpc.contact_force.solve_contact_force`.

``--bounds`` instead compares the branch-and-bound's bound kinds at N_c = 40,
K = 16 (leaves solved, the bound's CPU time, bound / optimum) over
``--instances`` instances per formulation, into ``bounds.json``.

Outputs in ``--out``: ``table.csv`` (one row per cell and back end),
``results.json``, ``bench_miqp.png``. Medians and p90 over the timed calls of
own answers in a cell; the machine is shared, so read medians side by side
(the system load average is recorded with the results).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

PAPER_TABLE_MS = {  # Table I (Gurobi): K -> N_c -> ms
    16: {5: 5.2, 10: 9.7, 20: 18.7, 40: 35.9},
    8: {5: 3.2, 10: 5.2, 20: 9.8, 40: 19.8},
    4: {5: 1.8, 10: 2.9, 20: 5.4, 40: 10.2},
}
PAPER_SINGLE_QP_MS = 0.11
STEPS = (4, 8, 16)
CANDIDATES = (5, 10, 20, 40)
MASS = 62.5  # kg, the paper's robot
KAPPA = 1.0
# The branch-and-bound's aim at N_c = 40, K = 16 (median wall time): small against the
# 100 ms Stage-1 tick it shares with the MPC, and below the paper's Gurobi (5.2-35.9 ms).
AIM_BRANCH_AND_BOUND_MS = {"qp1": 3.0, "qp2": 6.0}
OWN_STATUSES = ("exact", "bnb_optimal", "gurobi_optimal")
AGREEMENT_TOLERANCE = 1e-4  # relative cost
AGREEMENT_ABS_N2 = 1e-9  # absolute cost, N^2: QP2 instances whose optimum is zero force


def random_instance(rng: np.random.Generator, candidates: int, steps: int):
    """A seeded random planning instance: (list of ContactCandidate, delta, com, cdd)."""
    from pydrake.math import RollPitchYaw

    from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal

    wall = rotation_from_normal((-1.0, 0.0, 0.0))
    listed = []
    for i in range(candidates):
        R = RollPitchYaw(rng.normal(size=3) * 0.3).ToRotationMatrix().matrix() @ wall
        listed.append(ContactCandidate(
            (rng.uniform(0.4, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(0.7, 1.4)), R,
            rng.uniform(0.2, 1.0), rng.uniform(60.0, 300.0), name=f"c{i}",
        ))
    ramp = np.linspace(0.4, 1.0, steps)
    delta = np.column_stack([-rng.uniform(0.0, 0.05) * ramp, rng.uniform(-0.02, 0.02) * ramp])
    com = np.column_stack([np.linspace(0.0, 0.1, steps), np.zeros(steps), np.full(steps, 0.78)])
    cdd = np.column_stack([rng.uniform(-1.0, 2.0, steps), rng.uniform(-0.5, 0.5, steps)])
    return listed, delta, com, cdd


def _timed(call, repeats, cpu_times=None):
    """(results, wall times in s) of ``repeats`` calls; CPU times appended to ``cpu_times``."""
    times, results = [], []
    for _ in range(repeats):
        cpu = time.process_time()
        start = time.perf_counter()
        results.append(call())
        times.append(time.perf_counter() - start)
        if cpu_times is not None:
            cpu_times.append(time.process_time() - cpu)
    return results, times


def _stats_ms(times):
    if not times:
        return None, None
    values = 1e3 * np.asarray(times)
    return float(np.median(values)), float(np.percentile(values, 90))


def _agrees(plan, reference) -> bool:
    if reference.index is None or plan.index is None:
        return reference.index is None and plan.index is None
    return abs(plan.cost - reference.cost) <= AGREEMENT_TOLERANCE * reference.cost + \
        AGREEMENT_ABS_N2


def run_benchmark(instances: int, repeats: int, bnb_repeats: int, seed: int, methods,
                  progress=None, formulation: str = "qp1") -> dict:
    """Times every back end on every cell; returns a JSON-ready dict (prints nothing)."""
    from drake_handmpc.contact_force import Qp1ContactForce, solve_contact_force
    from drake_handmpc.contact_planner import (
        GUROBI_SIZE_LIMIT,
        gurobi_available,
        miqp_variable_count,
        plan_contact,
    )
    from drake_handmpc.core.contacts import stack_candidates

    have_gurobi = gurobi_available()
    cells = []
    for K in STEPS:
        for N in CANDIDATES:
            rng = np.random.default_rng([seed, K, N])
            counts = {m: {"instances": 0, "own": 0, "agree": 0, "fallbacks": 0,
                          "incomplete": 0, "raises": 0, "skipped": 0} for m in methods}
            timings = {m: [] for m in methods}
            cpu_timings = {m: [] for m in methods}
            leaves_solved = {m: [] for m in methods}
            statuses = {m: {} for m in methods}
            gurobi_runtime = []
            skipped = {}
            for _ in range(instances):
                # Only instances with a feasible candidate: the others are decided before
                # much work and would flatter every back end but enumerate.
                for _attempt in range(100):
                    listed, delta, com, cdd = random_instance(rng, N, K)
                    stacked = stack_candidates(listed)
                    reference = plan_contact(stacked, delta, com, cdd, mass=MASS, kappa=KAPPA,
                                             formulation=formulation)
                    if reference.index is not None:
                        break
                for method in methods:
                    record = counts[method]
                    if method == "gurobi":
                        if not have_gurobi:
                            skipped[method] = "gurobipy not installed"
                            record["skipped"] += 1
                            continue
                        if miqp_variable_count(N, K, formulation) > GUROBI_SIZE_LIMIT:
                            skipped[method] = "skipped: license size"
                            record["skipped"] += 1
                            continue
                    backend = "enumerate" if method.startswith("enumerate") else method
                    source = listed if method == "enumerate_list" else stacked
                    count = repeats if backend == "enumerate" else bnb_repeats
                    record["instances"] += 1
                    cpu = []
                    try:
                        plans, times = _timed(
                            lambda s=source, b=backend, d=delta, c=com, a=cdd: plan_contact(
                                s, d, c, a, mass=MASS, kappa=KAPPA, method=b,
                                formulation=formulation,
                            ),
                            count, cpu,
                        )
                    except Exception as error:  # counted, never hidden
                        record["raises"] += 1
                        key = f"raised {type(error).__name__}"
                        statuses[method][key] = statuses[method].get(key, 0) + 1
                        continue
                    plan = plans[-1]
                    key = plan.status.split(":")[0]
                    statuses[method][key] = statuses[method].get(key, 0) + 1
                    if plan.status.startswith("skipped"):
                        skipped[method] = plan.status
                        record["instances"] -= 1
                        record["skipped"] += 1
                        continue
                    if "fallback" in plan.status:
                        record["fallbacks"] += 1
                        continue
                    if plan.status not in OWN_STATUSES:
                        record["incomplete"] += 1
                        continue
                    record["own"] += 1
                    record["agree"] += _agrees(plan, reference)
                    timings[method].extend(times)
                    cpu_timings[method].extend(cpu)
                    if "solved" in plan.details:
                        leaves_solved[method].append(plan.details["solved"])
                    if method == "gurobi":
                        gurobi_runtime.extend(p.details["gurobi_runtime_s"] for p in plans
                                              if "gurobi_runtime_s" in p.details)
            row = {"K": K, "N_c": N, "paper_gurobi_ms": PAPER_TABLE_MS[K][N], "methods": {}}
            for method in methods:
                median, p90 = _stats_ms(timings[method])
                cpu_median, cpu_p90 = _stats_ms(cpu_timings[method])
                solved = leaves_solved[method]
                row["methods"][method] = {
                    "median_ms": median, "p90_ms": p90, "cpu_median_ms": cpu_median,
                    "cpu_p90_ms": cpu_p90,
                    "mean_leaves_solved": float(np.mean(solved)) if solved else None,
                    "calls": len(timings[method]),
                    **counts[method], "agree_with_enumerate": counts[method]["agree"],
                    "statuses": statuses[method], "skipped_reason": skipped.get(method),
                }
            if gurobi_runtime:
                row["methods"]["gurobi"]["gurobi_runtime_median_ms"] = float(
                    1e3 * np.median(gurobi_runtime)
                )
            cells.append(row)
            if progress is not None:
                progress(1)
    # The single-contact QP once in contact (K = 16 steps, one candidate).
    rng = np.random.default_rng([seed, 1])
    listed, delta, com, cdd = random_instance(rng, 1, 16)
    fast = Qp1ContactForce(listed[0], MASS, KAPPA)
    _, fast_times = _timed(lambda: fast.solve(delta, com, cdd), 20 * repeats)
    _, full_times = _timed(
        lambda: solve_contact_force(listed[0], delta, com, cdd, mass=MASS, kappa=KAPPA),
        5 * repeats,
    )
    _, qp2_times = _timed(
        lambda: solve_contact_force(listed[0], delta, com, cdd, mass=MASS, kappa=KAPPA,
                                    formulation="qp2"),
        max(repeats // 4, 5),
    )
    single = {}
    for name, times in (("qp1_in_contact_fast", fast_times), ("qp1_solve_contact_force",
                                                              full_times),
                        ("qp2_daqp_solve_contact_force", qp2_times)):
        median, p90 = _stats_ms(times)
        single[name] = {"median_ms": median, "p90_ms": p90, "calls": len(times), "K": 16}
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {
        "cells": cells,
        "single_contact": single,
        "paper_single_qp_ms": PAPER_SINGLE_QP_MS,
        "aim_branch_and_bound_N40_K16_ms": AIM_BRANCH_AND_BOUND_MS[formulation],
        "settings": {"instances": instances, "repeats": repeats, "bnb_repeats": bnb_repeats,
                     "seed": seed, "methods": list(methods), "mass": MASS, "kappa": KAPPA,
                     "formulation": formulation},
        "machine": {"python": platform.python_version(), "processor": platform.processor(),
                    "node": platform.node(), "load_average_at_end": load,
                    "cpu_count": os.cpu_count()},
    }


def bound_study(instances: int, seed: int, K: int = 16, N: int = 40) -> dict:
    """Per formulation and bound kind of the branch-and-bound: leaves solved best-first
    (median, p90, max) and the bound's CPU time over ``instances`` seeded instances with a
    feasible candidate (prints nothing)."""
    from drake_handmpc.contact_planner import miqp_data, plan_contact
    from drake_handmpc.contact_planner.branch_and_bound import (
        BOUND_KINDS,
        leaf_bounds,
        solve_branch_and_bound,
    )
    from drake_handmpc.core.contacts import stack_candidates

    study = {}
    for formulation in ("qp1", "qp2"):
        rng = np.random.default_rng([seed, K, N, 1])
        kinds = [k for k in BOUND_KINDS if k != "dual" or formulation == "qp2"]
        solved = {k: [] for k in kinds}
        cpu = {k: [] for k in kinds}
        ratio = {k: [] for k in kinds}
        wrong = {k: 0 for k in kinds}
        done = 0
        while done < instances:
            listed, delta, com, cdd = random_instance(rng, N, K)
            stacked = stack_candidates(listed)
            reference = plan_contact(stacked, delta, com, cdd, mass=MASS, kappa=KAPPA,
                                     formulation=formulation)
            if reference.index is None:
                continue
            done += 1
            data = miqp_data(stacked, delta, com, cdd, MASS, KAPPA, formulation, 0.02, None,
                             None, hull=False)
            exact = reference.candidate_costs
            finite = np.isfinite(exact)
            for kind in kinds:
                start = time.process_time()
                for _ in range(10):
                    bounds = leaf_bounds(data, kind)
                cpu[kind].append((time.process_time() - start) / 10)
                positive = finite & (exact > 0.0)
                if np.any(positive):
                    ratio[kind].append(float(np.median(bounds[positive] / exact[positive])))
                result = solve_branch_and_bound(data, 1000, bound=kind)
                solved[kind].append(result.details["solved"])
                wrong[kind] += abs(result.cost - reference.cost) > 1e-6 * reference.cost
        study[formulation] = {
            kind: {"leaves_median": float(np.median(solved[kind])),
                   "leaves_p90": float(np.percentile(solved[kind], 90)),
                   "leaves_max": int(np.max(solved[kind])),
                   "bound_cpu_median_ms": float(1e3 * np.median(cpu[kind])),
                   "bound_over_optimum_median": float(np.median(ratio[kind])),
                   "cost_off_by_1e-6": int(wrong[kind])}
            for kind in kinds}
    return {"K": K, "N_c": N, "instances": instances, "seed": seed, "bounds": study}


def print_bound_study(study: dict) -> None:
    print(f"branch-and-bound bounds at N_c = {study['N_c']}, K = {study['K']}, "
          f"{study['instances']} instances with a feasible candidate: leaves solved best-first "
          "(median / p90 / max), the bound's CPU time (median), the median over instances of "
          "the median bound / exact leaf cost on feasible leaves of positive cost, answers off "
          "by > 1e-6 rel")
    for formulation, kinds in study["bounds"].items():
        for kind, info in kinds.items():
            print(f"  {formulation} {kind:>13s}: leaves {info['leaves_median']:.0f} / "
                  f"{info['leaves_p90']:.0f} / {info['leaves_max']}, bound "
                  f"{info['bound_cpu_median_ms']:.3f} ms, bound/optimum "
                  f"{info['bound_over_optimum_median']:.4f}, off {info['cost_off_by_1e-6']}")


def _format(value):
    return "   -   " if value is None else f"{value:7.3f}"


def print_table(results: dict) -> None:
    methods = results["settings"]["methods"]
    print(f"formulation {results['settings']['formulation']}: median / p90 wall and CPU "
          "time of plan_contact [ms] over own answers (CPU = the process's time, the part a "
          "loaded machine does not inflate); leaves = mean leaf QPs solved; own = the back "
          "end's own answers of the timed instances; agree = own answers with enumerate's "
          "cost (1e-4 rel); fb = fallbacks; inc = incomplete (node limit, unsolved node); "
          "raise = exceptions; paper = Gurobi, Table I; gurobi_rt = Gurobi's own Runtime")
    print(f"{'K':>3s} {'N_c':>4s} {'back end':>16s} {'median':>8s} {'p90':>8s} {'cpu':>8s} "
          f"{'cpu p90':>8s} {'leaves':>6s} {'own':>7s} "
          f"{'agree':>6s} {'fb':>3s} {'inc':>3s} {'raise':>5s} {'gurobi_rt':>9s} {'paper':>6s}")
    for row in results["cells"]:
        for method in methods:
            info = row["methods"][method]
            if info["median_ms"] is None and not info["instances"]:
                reason = info.get("skipped_reason") or "no instance"
                print(f"{row['K']:3d} {row['N_c']:4d} {method[:16]:>16s}   {reason}")
                continue
            runtime = info.get("gurobi_runtime_median_ms")
            runtime_text = f"{runtime:9.3f}" if runtime is not None else f"{'-':>9s}"
            leaves = info.get("mean_leaves_solved")
            leaves_text = f"{leaves:6.2f}" if leaves is not None else f"{'-':>6s}"
            print(f"{row['K']:3d} {row['N_c']:4d} {method[:16]:>16s} "
                  f"{_format(info['median_ms'])} {_format(info['p90_ms'])} "
                  f"{_format(info['cpu_median_ms'])} {_format(info.get('cpu_p90_ms'))} "
                  f"{leaves_text} "
                  f"{info['own']:3d}/{info['instances']:<3d} {info['agree']:6d} "
                  f"{info['fallbacks']:3d} {info['incomplete']:3d} {info['raises']:5d} "
                  f"{runtime_text} {row['paper_gurobi_ms']:6.1f}")
    for name, info in results["single_contact"].items():
        print(f"single contact, K=16, {name}: median {info['median_ms']:.4f} ms, "
              f"p90 {info['p90_ms']:.4f} ms (paper 0.11 ms)")


def print_comparisons(results: dict) -> None:
    """The back ends against the paper's Gurobi times (Table I) and against gurobipy in the
    same run, printed (never asserted)."""
    methods = results["settings"]["methods"]
    cells = results["cells"]
    if "branch_and_bound" in methods:
        slower = [(r["K"], r["N_c"], r["methods"]["branch_and_bound"]["median_ms"],
                   r["paper_gurobi_ms"]) for r in cells
                  if r["methods"]["branch_and_bound"]["median_ms"] is None
                  or r["methods"]["branch_and_bound"]["median_ms"] > r["paper_gurobi_ms"]]
        listed = "".join(f"; K={k} N_c={n}: {m if m is None else round(m, 2)} > {p} ms"
                         for k, n, m, p in slower)
        print(f"branch_and_bound median within the paper's Gurobi time (Table I) in "
              f"{len(cells) - len(slower)}/{len(cells)} cells{listed}")
        big = next(r for r in cells if r["K"] == 16 and r["N_c"] == 40)
        median = big["methods"]["branch_and_bound"]["median_ms"]
        cpu = big["methods"]["branch_and_bound"]["cpu_median_ms"]
        aim = AIM_BRANCH_AND_BOUND_MS[results["settings"]["formulation"]]
        within = "within" if median is not None and median <= aim else "over"
        print(f"branch_and_bound at N_c=40, K=16: {_format(median).strip()} ms median wall "
              f"({_format(cpu).strip()} ms CPU), {within} the package's aim of {aim} ms "
              f"(small against the 100 ms Stage-1 tick)")
        if "gurobi" in methods:
            side = [(r["K"], r["N_c"], r["methods"]["branch_and_bound"]["median_ms"],
                     r["methods"]["gurobi"]["median_ms"]) for r in cells
                    if r["methods"]["gurobi"]["median_ms"] is not None
                    and r["methods"]["branch_and_bound"]["median_ms"] is not None]
            faster = sum(b <= g for _, _, b, g in side)
            print(f"branch_and_bound faster than gurobipy (wall, same run): {faster}/"
                  f"{len(side)} cells where the license accepts the model"
                  + "".join(f"; K={k} N_c={n}: {b:.2f} vs {g:.2f} ms" for k, n, b, g in side))
    big = next(r for r in cells if r["K"] == 16 and r["N_c"] == 40)
    for method in ("enumerate", "branch_and_bound"):
        if method in methods:
            median = big["methods"][method]["median_ms"]
            print(f"{method} at N_c=40, K=16: {_format(median).strip()} ms median (the "
                  f"paper's Gurobi: {big['paper_gurobi_ms']} ms)")


def write_outputs(out: Path, results: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    with open(out / "table.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["K", "N_c", "method", "median_ms", "p90_ms", "cpu_median_ms",
                         "cpu_p90_ms", "mean_leaves_solved", "calls", "instances",
                         "own", "agree_with_enumerate", "fallbacks", "incomplete", "raises",
                         "skipped", "gurobi_runtime_median_ms", "paper_gurobi_ms"])
        for row in results["cells"]:
            for method, info in row["methods"].items():
                writer.writerow([row["K"], row["N_c"], method, info["median_ms"], info["p90_ms"],
                                 info["cpu_median_ms"], info["cpu_p90_ms"],
                                 info["mean_leaves_solved"], info["calls"], info["instances"],
                                 info["own"],
                                 info["agree_with_enumerate"], info["fallbacks"],
                                 info["incomplete"], info["raises"],
                                 info["skipped_reason"] or "",
                                 info.get("gurobi_runtime_median_ms", ""),
                                 row["paper_gurobi_ms"]])
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(STEPS), figsize=(13, 4), sharey=True)
    for axis, K in zip(axes, STEPS, strict=True):
        rows = [r for r in results["cells"] if r["K"] == K]
        counts = [r["N_c"] for r in rows]
        axis.plot(counts, [r["paper_gurobi_ms"] for r in rows], "k--o", label="paper (Gurobi)")
        for method in results["settings"]["methods"]:
            values = [r["methods"][method]["median_ms"] for r in rows]
            points = [(c, v) for c, v in zip(counts, values, strict=True) if v is not None]
            if points:
                axis.plot(*zip(*points, strict=True), "-o", label=method)
        runtime = [(r["N_c"], r["methods"].get("gurobi", {}).get("gurobi_runtime_median_ms"))
                   for r in rows]
        runtime = [(c, v) for c, v in runtime if v is not None]
        if runtime:
            axis.plot(*zip(*runtime, strict=True), ":o", color="tab:red",
                      label="gurobi (own Runtime)")
        axis.set_yscale("log")
        axis.set_xscale("log", base=2)
        axis.set_xticks(list(CANDIDATES), [str(c) for c in CANDIDATES])
        axis.set_xlabel("candidates N_c")
        axis.set_title(f"K = {K} Delta Z steps")
        axis.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("median solve time [ms]")
    axes[0].legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(out / "bench_miqp.png", dpi=120)
    plt.close(figure)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.core.validation import seed_arg

    parser.add_argument("--out", type=Path, default=Path("out/bench_miqp"),
                        help="output folder (default out/bench_miqp)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--repeats", type=int, default=100,
                        help="timed calls per instance of the enumerate back ends (default 100)")
    parser.add_argument("--bnb-repeats", type=int, default=3,
                        help="timed calls per instance of branch_and_bound and gurobi")
    parser.add_argument("--instances", type=int, default=5, help="instances per cell")
    parser.add_argument("--seed", type=seed_arg, default=2018,
                        help="random seed of the instances, an integer in [0, 2^32)")
    parser.add_argument("--formulation", choices=("qp1", "qp2"), default="qp1",
                        help="the MIQP's force formulation (default qp1, the paper's Table I)")
    parser.add_argument("--methods", default="enumerate,enumerate_list,branch_and_bound,gurobi",
                        help="comma-separated back ends")
    parser.add_argument("--bounds", action="store_true",
                        help="instead: compare the branch-and-bound's bounds at N_c = 40, "
                             "K = 16 over --instances instances")


def run(args) -> int:
    from tqdm import tqdm

    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.core.validation import require_positive_int

    for name in ("repeats", "bnb_repeats", "instances"):
        require_positive_int(name, getattr(args, name))
    if args.bounds:
        study = bound_study(args.instances, args.seed)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "bounds.json").write_text(json.dumps(study, indent=2))
        print_bound_study(study)
        print(f"wrote {args.out}/bounds.json")
        return 0
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    allowed = ("enumerate", "enumerate_list", "branch_and_bound", "gurobi")
    for method in methods:
        if method not in allowed:
            raise ConfigError(f"--methods entry {method!r} must be one of {allowed}")
    if not methods:
        raise ConfigError(f"--methods {args.methods!r} names no back end; give a "
                          f"comma-separated subset of {','.join(allowed)}")
    with tqdm(total=len(STEPS) * len(CANDIDATES), desc="bench-miqp", unit="cell",
              disable=args.no_progress) as bar:
        results = run_benchmark(args.instances, args.repeats, args.bnb_repeats, args.seed,
                                methods, progress=bar.update, formulation=args.formulation)
    write_outputs(Path(args.out), results)
    print_table(results)
    print_comparisons(results)
    for row in results["cells"]:
        for method, info in row["methods"].items():
            if info["instances"] and info["agree"] != info["instances"]:
                print(f"  K={row['K']} N_c={row['N_c']} {method}: own answers "
                      f"{info['own']}/{info['instances']}, agreeing with enumerate "
                      f"{info['agree']} ({info['statuses']})")
    print(f"wrote {args.out}/results.json, table.csv, bench_miqp.png")
    return 0
