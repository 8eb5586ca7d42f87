"""``drake-handmpc push-sweep``: max recoverable impulse with and without the hand (paper Fig. 4).

Three wall distances, allowing zero, one and two recovery steps before hand
contact (``wall_y = 0.45, 0.70, 0.95 m``; the rule is in
:mod:`drake_handmpc.sweeps.push`), x with and without the hand x
five push onsets across the stride (gait phases 0, 0.2, 0.4, 0.6, 0.8 of the
2.2 s stride). Every push acts toward the wall (+y) for a fixed 0.1 s; per case
the largest survived force is found by bisection (0 .. 800 N down to 5 N) and
the maximum recoverable impulse is force x duration.

``--plant humanoid`` (the default) runs the humanoid closed
loop ``drake_handmpc.closed_loop.run_closed_loop`` on the shipped demo scenario
with each case's wall and push (``sweeps.push.humanoid_scenario``); in a
version without it the command says so and exits with status 2 before writing
anything. ``--plant lipm`` runs the reduced closed loop (``lipm-push``).

Runs through the sweep runner (``--executor serial|process|ray``, resumable:
rerun the same command to continue an interrupted sweep). Writes into ``--out``
(default ``out/push_sweep``): the runner's ``manifest.json`` and
``results.jsonl``; ``push_sweep.csv`` (one row per case); ``results.json``
(per cell the max impulse with and without the hand and the improvement in
percent; per distance the means over the phases beside the paper's +233 %,
+156 %, +13 %); ``push_sweep.png`` (bars
like Fig. 4, and the impulse over the gait phase).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from drake_handmpc.experiments import push_recovery as pr
from drake_handmpc.sweeps import add_executor_arguments, push, push_tables, save_figure

DEFAULT_PHASES = (0.0, 0.2, 0.4, 0.6, 0.8)
"""Push onsets, fractions of the stride (see drake_handmpc.sweeps.push's module docstring)."""

WORKER = push.WORKER


def add_arguments(parser: argparse.ArgumentParser) -> None:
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
    the bars show; the headline compared with the paper) and
    ``mean_improvement_percent`` (the mean of the per-phase improvements).
    Means use only the phases where both cases finished.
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
            "any_censored": any(c[side]["censored"] for c in complete
                                for side in ("with_hand", "without_hand")),
            "paper_improvement_percent": push.PAPER_IMPROVEMENT_PERCENT.get(k),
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
            if d["paper_improvement_percent"] is not None else "")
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
    summary, out, code = pr.run_push_cases_cli(args, sweep_cases, "push-sweep", summarize,
                                               "push_sweep.csv")
    if summary is None:
        return code
    plot_push_sweep(summary, out / "push_sweep.png")
    print("max recoverable impulse, mean over the gait phases, N s; gain = 100 (with - "
          "without) / without; paper = the gain of the paper's Fig. 4")
    print(f"{'steps':>5s} {'wall y':>7s} {'without':>9s} {'with':>9s} {'gain':>8s} "
          f"{'paper':>7s}")
    for d in summary["per_distance"]:
        print(f"{d['recovery_steps']:5d} {d['wall_y_m']:7.2f} "
              f"{pr.show(d['mean_max_impulse_without_hand_ns'], '9.2f'):>9s} "
              f"{pr.show(d['mean_max_impulse_with_hand_ns'], '9.2f'):>9s} "
              f"{pr.show(d['improvement_of_means_percent'], '+7.0f'):>7s}% "
              f"{pr.show(d['paper_improvement_percent'], '+6.0f'):>6s}%")
    return pr.finish_push_cases_cli(summary, out, "results.json, push_sweep.csv, push_sweep.png")
