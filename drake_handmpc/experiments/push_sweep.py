"""``drake-handmpc push-sweep``: max recoverable impulse with and without the hand (paper Fig. 4).

The protocol (the defaults; the same on both plants):

- Gait phase: the fraction of the 2.2 s stride elapsed at push onset, counted from
  the first lift-off of the wall-side foot. The wall-side foot swings for phases in
  [0, 0.4545) (touchdown 1.0 s after its lift-off), both feet stand until 0.5, the
  far foot swings from 0.5. Pushes at phases 0, 0.2, 0.4, 0.6, 0.8.
- Walls at the distances that allow 0 / 1 / 2 recovery steps toward the wall
  (wall_y = 0.45, 0.70, 0.95 m; footsteps kept 0.35 m from the wall face).
- Every push acts toward the wall (+y) for a fixed 0.1 s. Each run lasts until
  1.0 s after the wall-side foot's second touchdown after the push (two wall-side
  steps can follow any push).
- Per cell three cases: with the hand (Stage 1 on the conservative polygon, the
  hand's trigger, as the paper; --hand-polygon real plans it on the real foot like
  the strongest baseline, so the hand only adds to the same stepping); the
  strongest stepping-only baseline (no hand, Stage 1 on the real foot scaled by
  0.9: a 6 mm lateral margin on the reduced model's foot), the reference of every
  headline gain; the paper-like baseline (no hand, the conservative polygon),
  reported beside it (--baselines chooses).
- Per case the largest survived force is found by bisection from 0 N to
  --force-max down to --force-tol (default 800 N, 5 N: the impulse to 0.5 N s);
  the maximum recoverable impulse is force x duration. Bisection assumes a
  harder push never makes recovery easier, so every case also runs --grid-points
  (4) pushes evenly spaced below the bracket: a failing one marks the cell
  non-monotonic and the bracket moves below the lowest failing push.
- Every run records its steps toward the wall before the hand's first contact
  and each touchdown after the push, with its width and whether it sits at a
  step-width limit or at the wall's no-step line.

``--plant humanoid`` (the default) runs the humanoid closed
loop ``drake_handmpc.running.closed_loop.run_closed_loop`` on the shipped demo scenario
with each case's wall and push (``sweeps.push.case_scenario``); in a
version without it the command says so and exits with status 2 before writing
anything. ``--plant lipm`` runs the reduced closed loop (``lipm-push``).

A push counts as recovered within the contact's limits only if the robot did
not fall, the hand's true normal force stayed within its candidate's limit, the
hand slipped on at most 5 % of its contact samples and, on the humanoid, no arm
link entered a surface (``drake_handmpc.running.push_limits``); every case
reports that bracket (the one every gain uses) and the survived-at-all bracket
beside it, each with what failed first in its smallest failing push (arm in a
surface, hand force limit, hand slip, torque limit, hand late, no feasible
candidate, softened Stage-1 plan, the fall's reason, ...). The two bisections
share their runs, and a push recovered within the limits counts as survived.

Runs through the sweep runner (``--executor serial|process|ray``, resumable:
rerun the same command to continue an interrupted sweep). Writes into ``--out``
(default ``out/push_sweep``): the runner's ``manifest.json`` and
``results.jsonl``; ``push_sweep.csv`` (one row per case); ``results.json``
(per cell both brackets with the hand and of both baselines, their limit reasons
and the gains in percent; per distance the means over the phases beside the paper's
+233 %, +156 %, +13 %; the non-monotonic cells); ``push_sweep.png`` (Fig. 4 per gait
phase: bars with and without the hand at each distance, the limit reason on each bar;
and the mean gains beside the paper's).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from drake_handmpc.experiments import push_recovery as pr
from drake_handmpc.sweeps import (
    add_executor_arguments,
    push,
    push_protocol,
    push_readme,
    push_tables,
    save_figure,
)

DEFAULT_PHASES = (0.0, 0.2, 0.4, 0.6, 0.8)
"""Push onsets, fractions of the stride (see drake_handmpc.sweeps.push_protocol)."""

WORKER = push.WORKER


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    pr.add_push_arguments(parser, default_plant="humanoid",
                          default_distances=push_protocol.RECOVERY_STEP_LABELS,
                          default_phases=DEFAULT_PHASES, default_out="out/push_sweep")
    add_executor_arguments(parser)


def sweep_cases(args) -> list[push.PushRecoveryCase]:
    """The push-sweep grid: distances x phases x hand on/off, pushes toward the wall."""
    return pr.cases_from_args(args, [push_protocol.TOWARD_WALL_XY])


def summarize(records, cases) -> dict:
    """The results.json document from the runner's records (pure; prints nothing).

    ``per_distance[k]``, over the phases where both cases finished: the mean max impulse
    recovered within limits (``running.push_limits``) without and with the hand and
    ``improvement_of_means_percent`` (of those means: what the bars show; the headline
    compared with the paper), ``mean_improvement_percent`` (the mean of the
    per-phase improvements); the same for the survived-at-all bracket under
    ``survived_*`` beside it; and the limit reasons of each side, counted over the phases
    (``limit_reasons_*``: within limits; ``fall_limit_reasons_*``: survived at all).
    Every mean and gain is against the strongest stepping-only baseline
    (``without_hand``); the paper-like baseline's means and the gains over it beside
    (``*_paper_*``); the no-hand runs' stepping per phase (steps toward the wall at the
    bracket's survived push and at its first failing one, the wall-side touchdowns at the
    survived push); the non-monotonic cells. Means use only the phases where both cases
    finished (``mean_max_impulse_with_hand_all_phases_ns``: every finished hand case, for
    a sweep run without baselines).
    """
    cells = push_tables.pair_cells(records)
    per_distance = push_tables.per_distance_rows(cells)
    failed = [r for r in records if r["status"] != "ok"]
    durations = [float(r["duration_s"]) for r in records if r.get("duration_s") is not None]
    finished = sorted(r["finished_utc"] for r in records if r.get("finished_utc"))
    return {
        "command": "push-sweep",
        # Wall time of the cases (their sum; with N workers the sweep takes about 1/N of
        # it) and when the first and last finished: informative, not compared on resume.
        "timing": {"cases_wall_time_s": float(sum(durations)) if durations else None,
                   "first_finished_utc": finished[0] if finished else None,
                   "last_finished_utc": finished[-1] if finished else None},
        "settings": push_tables.grid_settings(cases),
        "push_direction_xy": list(push_protocol.TOWARD_WALL_XY),
        "improvement_definition": "100 (with - without) / without, of the max impulse (N s) "
                                  "recovered within limits (survived_*: survived at all)",
        "n_cases": len(cases),
        "n_recorded": len(records),
        "n_failed": len(failed),
        "failed": [{"case": r["case"], "error": push_tables.cell_side(r)["error"]} for r in failed],
        "cells": cells,
        "per_distance": per_distance,
        "paper_improvement_percent": {
            str(k): v for k, v in push_protocol.PAPER_IMPROVEMENT_PERCENT.items()},
    }


REASON_ABBREVIATIONS = {
    "none": "", "controller_qp_failure": "QP", "stage1_failure": "MPC",
    "hand_force_limit": "F", "hand_slip": "sl", "torque_limit": "tq", "arm_in_surface": "arm",
    "no_feasible_candidate": "nc", "hand_not_triggered": "nt", "hand_late": "late",
    "softened_plan": "soft", "pelvis_drop": "pel", "body_contact": "body",
    "capture_point": "cp", "simulation_error": "err",
}
"""The figure's short labels of the limit reasons (``running.push_limits.LIMIT_REASONS``)."""


def bar_label(side: dict | None) -> str:
    """The text under one bar of :func:`plot_push_sweep`: "not run" for a side the sweep
    has no case of, "failed" for a case that did not run to the end, else the
    abbreviation of what failed first in its smallest failing push."""
    if not side:
        return "not run"
    if side["status"] != "ok":
        return "failed"
    return REASON_ABBREVIATIONS.get(side.get("limit_reason") or "", "?")


def plot_push_sweep(summary: dict, path: Path, note: str = "") -> None:
    """Fig.-4-style bars: one panel per gait phase (max impulse recovered within limits,
    without and with the hand, at each wall distance; the survived-at-all bracket as a
    black tick, the limit reason under each bar: "failed" where the case did not run to
    the end, "not run" where the sweep has no such case), and a last panel with the means
    over the phases and their gains beside the paper's. ``note`` is added to the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    per_distance = summary["per_distance"]
    cells = summary["cells"]
    steps = [d["recovery_steps"] for d in per_distance]
    phases = sorted({c["gait_phase"] for c in cells})
    width = 0.38
    x = np.arange(len(steps))
    colours = {"without_hand": "tab:gray", "with_hand": "tab:blue"}
    offsets = {"without_hand": -width / 2, "with_hand": width / 2}

    def value(v):
        return np.nan if v is None else float(v)

    top = max([value(c[side][key]) for c in cells for side in colours
               for key in ("max_impulse_ns", "survived_max_impulse_ns")
               if c[side] and c[side][key] is not None] + [1.0])
    fig, axes = plt.subplots(1, len(phases) + 1,
                             figsize=(max(2.6 * (len(phases) + 1) + 1.0, 9.0), 4.8),
                             sharey=True, squeeze=False)
    axes = axes[0]
    used: set[str] = set()
    for axis, phase in zip(axes, phases, strict=False):
        for side, colour in colours.items():
            within, survived, reasons = [], [], []
            for k in steps:
                cell = next((c for c in cells if c["gait_phase"] == phase
                             and c["recovery_steps"] == k), None)
                data = cell[side] if cell else None
                within.append(value(data["max_impulse_ns"]) if data else np.nan)
                survived.append(value(data["survived_max_impulse_ns"]) if data else np.nan)
                reasons.append(bar_label(data))
            axis.bar(x + offsets[side], within, width, color=colour,
                     label=side.replace("_", " "))
            axis.plot(x + offsets[side], survived, "k_", ms=14, mew=1.5,
                      label="survived at all" if side == "with_hand" else None)
            used.update(r for r in reasons if r)
            for i, reason in enumerate(reasons):
                axis.text(x[i] + offsets[side], 0.02 * top, reason, ha="center", va="bottom",
                          fontsize=7, rotation=90, color="white" if within[i] > 0.1 * top
                          else "black")
        axis.set_title(f"gait phase {phase:g}", fontsize=9)
        axis.set_xticks(x, [f"{k}" for k in steps])
        axis.set_xlabel("recovery steps")
        axis.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("max impulse recovered within limits (N s)")
    mean_axis = axes[-1]
    for side, colour in colours.items():
        means = [value(d[f"mean_max_impulse_{side}_ns"]) for d in per_distance]
        survived = [value(d[f"survived_mean_max_impulse_{side}_ns"]) for d in per_distance]
        mean_axis.bar(x + offsets[side], means, width, color=colour)
        mean_axis.plot(x + offsets[side], survived, "k_", ms=14, mew=1.5)
    for i, d in enumerate(per_distance):
        gain, paper = d["improvement_of_means_percent"], d["paper_improvement_percent"]
        height = np.nanmax([value(d["mean_max_impulse_with_hand_ns"]),
                            value(d["survived_mean_max_impulse_with_hand_ns"]), 0.0])
        text = ("n/a" if gain is None else f"{gain:+.0f} %") + (
            "" if paper is None else f"\npaper {paper:+.0f} %")
        mean_axis.text(x[i], height + 0.03 * top, text, ha="center", va="bottom", fontsize=8)
    mean_axis.set_title("mean over the phases: gain", fontsize=9)
    mean_axis.set_xticks(x, [f"{k}" for k in steps])
    mean_axis.set_xlabel("recovery steps")
    mean_axis.grid(axis="y", alpha=0.3)
    mean_axis.set_ylim(0.0, 1.3 * top)
    handles, labels = axes[0].get_legend_handles_labels()
    settings = summary["settings"]
    label = push_readme.settings_label(settings)
    fig.suptitle(f"{settings['plant']}, Stage 1 {label}{note}: max "
                 f"impulse of a {settings['push_duration_s']:g} s push toward the wall\n"
                 f"bars: recovered within the contact's limits; ticks: survived at all; "
                 f"labels: what failed first", fontsize=9)
    fig.legend(handles, labels, loc="lower left", ncol=3, fontsize=8)
    names = {short: long for long, short in REASON_ABBREVIATIONS.items() if short}
    key = "; ".join(f"{short}: {names.get(short, short).replace('_', ' ')}"
                    for short in sorted(used - {"failed", "not run"}))
    fig.text(0.99, 0.02, f"what failed first: {key}", ha="right", va="bottom", fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 0.93))
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def run(args) -> int:
    summary, out, code = pr.run_push_cases_cli(args, sweep_cases, "push-sweep", summarize,
                                               "push_sweep.csv")
    if summary is None:
        return code
    plot_push_sweep(summary, out / "push_sweep.png")
    print("mean max impulse over the phases, N s: recovered within limits (survived at "
          "all); 'without': the strongest stepping-only baseline; 'paper-like': no hand on "
          "the conservative polygon; gain = 100 (with - without) / without; paper = the "
          "gain of the paper's Fig. 4; limit reasons without / with the hand")
    print(f"{'steps':>5s} {'wall y':>7s} {'without':>17s} {'with':>17s} {'gain':>15s} "
          f"{'paper-like':>17s} {'gain':>15s} {'paper':>7s}  reasons")
    for d in summary["per_distance"]:
        def pair(key, fmt, d=d):
            return (f"{pr.show(d[key], fmt).strip()} "
                    f"({pr.show(d['survived_' + key], fmt).strip()})")
        reasons = " / ".join(", ".join(f"{name} {count}" for name, count in
                                       d[f"limit_reasons_{side}"].items()) or "-"
                             for side in ("without_hand", "with_hand"))
        print(f"{d['recovery_steps']:5d} {d['wall_y_m']:7.2f} "
              f"{pair('mean_max_impulse_without_hand_ns', '.2f'):>17s} "
              f"{pair('mean_max_impulse_with_hand_ns', '.2f'):>17s} "
              f"{pair('improvement_of_means_percent', '+.0f'):>15s} "
              f"{pair('mean_max_impulse_without_hand_paper_ns', '.2f'):>17s} "
              f"{pair('improvement_over_paper_baseline_of_means_percent', '+.0f'):>15s} "
              f"{pr.show(d['paper_improvement_percent'], '+6.0f'):>6s}%  {reasons}")
    return pr.finish_push_cases_cli(summary, out, "results.json, push_sweep.csv, push_sweep.png")
