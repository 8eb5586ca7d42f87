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
  hand's trigger); the strongest stepping-only baseline (no hand, Stage 1 on the
  real foot scaled by 0.9: a 6 mm lateral margin on the reduced model's foot),
  the reference of every headline gain; the paper-like baseline (no hand, the
  conservative polygon), reported beside it (--baselines chooses).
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
loop ``drake_handmpc.closed_loop.run_closed_loop`` on the shipped demo scenario
with each case's wall and push (``sweeps.push.humanoid_scenario``); in a
version without it the command says so and exits with status 2 before writing
anything. ``--plant lipm`` runs the reduced closed loop (``lipm-push``).

Runs through the sweep runner (``--executor serial|process|ray``, resumable:
rerun the same command to continue an interrupted sweep). Writes into ``--out``
(default ``out/push_sweep``): the runner's ``manifest.json`` and
``results.jsonl``; ``push_sweep.csv`` (one row per case); ``results.json``
(per cell the max impulse with the hand and of both baselines and the gains in
percent; per distance the means over the phases beside the paper's +233 %,
+156 %, +13 % and the targets +150 %, +100 %, +25 %; the non-monotonic cells);
``push_sweep.png`` (bars like Fig. 4, and the impulse over the gait phase).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from drake_handmpc.experiments import push_recovery as pr
from drake_handmpc.sweeps import add_executor_arguments, push, push_tables, save_figure

DEFAULT_PHASES = (0.0, 0.2, 0.4, 0.6, 0.8)
"""Push onsets, fractions of the stride (see drake_handmpc.sweeps.push's module docstring)."""

WORKER = push.WORKER


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    pr.add_push_arguments(parser, default_plant="humanoid",
                          default_distances=push.RECOVERY_STEP_LABELS,
                          default_phases=DEFAULT_PHASES, default_out="out/push_sweep")
    add_executor_arguments(parser)


def sweep_cases(args) -> list[push.PushRecoveryCase]:
    """The push-sweep grid: distances x phases x hand on/off, pushes toward the wall."""
    return pr.cases_from_args(args, [push.TOWARD_WALL_XY])


def summarize(records, cases) -> dict:
    """The results.json document from the runner's records (pure; prints nothing).

    ``per_distance[k]``: the mean over the phases of the max impulse without
    and with the hand, ``improvement_of_means_percent`` (of those means: what
    the bars show; the headline compared with the paper and the target) and
    ``mean_improvement_percent`` (the mean of the per-phase improvements), both against
    the strongest stepping-only baseline; the paper-like baseline's mean and the gain
    over it; the no-hand runs' stepping per phase (steps toward the wall at the bracket's
    survived push and at its first failing one, the wall-side touchdowns at the survived
    push); the non-monotonic cells. Means use only the phases where both cases finished
    (``mean_max_impulse_with_hand_all_phases_ns``: every finished hand case, for a sweep
    run without baselines).
    """
    cells = push_tables.pair_cells(records)
    per_distance = []
    for k in sorted({cell["recovery_steps"] for cell in cells}):
        mine = [c for c in cells if c["recovery_steps"] == k]
        complete = [c for c in mine if c["with_hand"] and c["without_hand"]
                    and c["with_hand"]["status"] == "ok" and c["without_hand"]["status"] == "ok"]
        mean_with = push_tables.mean_or_none(c["with_hand"]["max_impulse_ns"] for c in complete)
        mean_without = push_tables.mean_or_none(c["without_hand"]["max_impulse_ns"]
                                                for c in complete)
        improvement = push_tables.improvement_percent(mean_with, mean_without)
        paper_complete = [c for c in complete if c["without_hand_paper"]
                          and c["without_hand_paper"]["status"] == "ok"]
        mean_with_paper_cells = push_tables.mean_or_none(
            c["with_hand"]["max_impulse_ns"] for c in paper_complete)
        mean_paper = push_tables.mean_or_none(c["without_hand_paper"]["max_impulse_ns"]
                                              for c in paper_complete)
        target = push.TARGET_IMPROVEMENT_PERCENT.get(k)
        per_distance.append({
            "recovery_steps": k,
            "wall_y_m": mine[0]["wall_y_m"],
            "n_phases": len(mine),
            "n_phases_complete": len(complete),
            "mean_max_impulse_without_hand_ns": mean_without,
            "mean_max_impulse_with_hand_ns": mean_with,
            "improvement_of_means_percent": improvement,
            "mean_improvement_percent": push_tables.mean_or_none(
                c["improvement_percent"] for c in complete),
            "mean_max_impulse_with_hand_all_phases_ns": push_tables.mean_or_none(
                c["with_hand"]["max_impulse_ns"] for c in mine
                if c["with_hand"] and c["with_hand"]["status"] == "ok"),
            "n_phases_complete_paper_baseline": len(paper_complete),
            "mean_max_impulse_without_hand_paper_ns": mean_paper,
            "improvement_over_paper_baseline_of_means_percent":
                push_tables.improvement_percent(mean_with_paper_cells, mean_paper),
            "steps_toward_wall_without_hand": [c["without_hand"].get("steps_toward_wall")
                                               for c in complete],
            "steps_toward_wall_without_hand_at_first_fall": [
                c["without_hand"].get("steps_toward_wall_at_first_fall") for c in complete],
            "stepping_without_hand": [
                {"gait_phase": c["gait_phase"],
                 "steps_toward_wall": c["without_hand"].get("steps_toward_wall"),
                 "steps_toward_wall_at_first_fall":
                     c["without_hand"].get("steps_toward_wall_at_first_fall"),
                 "wall_side_touchdowns": [
                     {key: f[key] for key in ("time_s", "y_m", "width_m", "at_max_width",
                                              "at_wall_limit")}
                     for f in c["without_hand"].get("footsteps") or [] if f["foot"] == "wall"]}
                for c in complete],
            "non_monotonic_cells": [
                {"gait_phase": c["gait_phase"], "side": side}
                for c in mine for side in ("with_hand", "without_hand", "without_hand_paper")
                if c[side] and c[side].get("non_monotonic")],
            "any_censored": any(c[side]["censored"] for c in complete
                                for side in ("with_hand", "without_hand")),
            "paper_improvement_percent": push.PAPER_IMPROVEMENT_PERCENT.get(k),
            "target_improvement_percent": target,
            "meets_target": (None if improvement is None or target is None
                             else bool(improvement >= target)),
        })
    failed = [r for r in records if r["status"] != "ok"]
    return {
        "command": "push-sweep",
        "settings": push_tables.grid_settings(cases),
        "push_direction_xy": list(push.TOWARD_WALL_XY),
        "improvement_definition": "100 (with - without) / without, of the max recoverable "
                                  "impulse (N s)",
        "n_cases": len(cases),
        "n_recorded": len(records),
        "n_failed": len(failed),
        "failed": [{"case": r["case"], "error": push_tables.cell_side(r)["error"]} for r in failed],
        "cells": cells,
        "per_distance": per_distance,
        "paper_improvement_percent": {str(k): v for k, v in push.PAPER_IMPROVEMENT_PERCENT.items()},
        "target_improvement_percent": {str(k): v
                                       for k, v in push.TARGET_IMPROVEMENT_PERCENT.items()},
    }


def plot_push_sweep(summary: dict, path: Path) -> None:
    """Fig.-4-like bars (mean over phases, with/without hand) and the impulse over the phase."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    per_distance = summary["per_distance"]
    cells = summary["cells"]
    fig, (bars, lines) = plt.subplots(1, 2, figsize=(12, 4.8))
    x = np.arange(len(per_distance))
    width = 0.38

    def value(v):
        return np.nan if v is None else v

    without = [value(d["mean_max_impulse_without_hand_ns"]) for d in per_distance]
    with_hand = [value(d["mean_max_impulse_with_hand_ns"]) for d in per_distance]
    bars.bar(x - width / 2, without, width, color="tab:gray", label="without hand")
    bars.bar(x + width / 2, with_hand, width, color="tab:blue", label="with hand")
    for i, d in enumerate(per_distance):
        mine = [c for c in cells if c["recovery_steps"] == d["recovery_steps"]]
        for offset, side in ((-width / 2, "without_hand"), (width / 2, "with_hand")):
            ys = [c[side]["max_impulse_ns"] for c in mine
                  if c[side] and c[side]["max_impulse_ns"] is not None]
            bars.plot(np.full(len(ys), i + offset), ys, "k.", ms=4)
        top = np.nanmax([without[i], with_hand[i], 0.0])
        gain = d["improvement_of_means_percent"]
        text = ("n/a" if gain is None else f"{gain:+.0f} %") + (
            f"\npaper {d['paper_improvement_percent']:+.0f} %"
            if d["paper_improvement_percent"] is not None else "") + (
            f", target {d['target_improvement_percent']:+.0f} %"
            if d["target_improvement_percent"] is not None else "")
        bars.text(i, top * 1.03 + 0.1, text, ha="center", va="bottom", fontsize=8)
    bars.set_xticks(x, [f"{d['recovery_steps']} step(s)\nwall y={d['wall_y_m']:.2f} m"
                        for d in per_distance])
    bars.set_ylabel("max recoverable impulse (N s)")
    bars.set_title(f"mean over {len(summary['cells']) // max(1, len(per_distance))} push "
                   f"phase(s), {summary['settings']['plant']}, push "
                   f"{summary['settings']['push_duration_s']:g} s")
    bars.legend(loc="upper right", fontsize=8)
    bars.margins(y=0.25)
    for i, d in enumerate(per_distance):
        mine = sorted((c for c in cells if c["recovery_steps"] == d["recovery_steps"]),
                      key=lambda c: c["gait_phase"])
        phases = [c["gait_phase"] for c in mine]
        # One colour per distance; dashed without the hand, solid with it.
        for side, style, marker in (("without_hand", "--", "s"), ("with_hand", "-", "o")):
            ys = [value(c[side]["max_impulse_ns"]) if c[side] else np.nan for c in mine]
            lines.plot(phases, ys, style, marker=marker, color=f"C{i}",
                       label=f"{d['recovery_steps']} step(s), {side.replace('_', ' ')}")
    lines.set_xlabel("gait phase at push onset (fraction of the 2.2 s stride)")
    lines.set_ylabel("max recoverable impulse (N s)")
    lines.legend(fontsize=7)
    lines.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def run(args) -> int:
    records, cases, code = pr.run_push_cases_cli(args, sweep_cases, "push-sweep")
    if records is None:
        return code
    out = Path(args.out)
    summary = summarize(records, cases)
    push_tables.write_json(out / "results.json", summary)
    push_tables.write_csv(out / "push_sweep.csv", push_tables.case_rows(records))
    plot_push_sweep(summary, out / "push_sweep.png")
    print(f"{'steps':>5s} {'wall y':>7s} {'without':>9s} {'with':>9s} {'gain':>8s} "
          f"{'paper-like':>10s} {'gain':>8s} {'paper':>7s} {'target':>7s}   "
          "(mean max impulse over phases, N s; 'without': the strongest stepping-only "
          "baseline)")
    for d in summary["per_distance"]:
        print(f"{d['recovery_steps']:5d} {d['wall_y_m']:7.2f} "
              f"{pr.show(d['mean_max_impulse_without_hand_ns'], '9.2f'):>9s} "
              f"{pr.show(d['mean_max_impulse_with_hand_ns'], '9.2f'):>9s} "
              f"{pr.show(d['improvement_of_means_percent'], '+7.0f'):>7s}% "
              f"{pr.show(d['mean_max_impulse_without_hand_paper_ns'], '10.2f'):>10s} "
              f"{pr.show(d['improvement_over_paper_baseline_of_means_percent'], '+7.0f'):>7s}% "
              f"{pr.show(d['paper_improvement_percent'], '+6.0f'):>6s}% "
              f"{pr.show(d['target_improvement_percent'], '+6.0f'):>6s}%")
    if summary["n_failed"]:
        print(f"{summary['n_failed']} case(s) failed; see results.json 'failed'", file=sys.stderr)
    print(f"wrote {out}/results.json, push_sweep.csv, push_sweep.png")
    return 1 if summary["n_failed"] else 0
