"""``drake-handmpc push-map``: push direction x gait phase x wall distance, hand on and off.

The robustness map beyond the paper's three bars: for every push
direction (8 by default: 0, 45, ..., 315 degrees from +x toward +y; 90 degrees
pushes toward the wall on the robot's left), every gait phase (10 by default:
0, 0.1, ..., 0.9 of the 2.2 s stride from the wall-side foot's first lift-off) and every wall
distance (0, 1, 2 recovery steps before hand contact, see
:mod:`drake_handmpc.sweeps.push`), with the hand and without it (the strongest
stepping-only baseline: Stage 1 on the real foot; ``--baselines both`` adds the
paper-like one),
the maximum recoverable impulse at a fixed push duration (0.1 s) by bisection
on the push force. The full default map is 8 x 10 x 3 x 2 = 480 cases of about
9 closed-loop runs each; ``--directions``, ``--phases`` and ``--distances``
shrink it.

``--plant lipm`` (the default here: the quick maps on the reduced closed loop
of ``lipm-push``); ``--plant humanoid`` runs the humanoid closed loop (about a
second of wall time per simulated second, so a full map is hours on one
machine: point it at a Ray cluster with ``--ray-address``).

Runs through the sweep runner (``--executor serial|process|ray``, resumable).
Writes into ``--out`` (default ``out/push_map``): the runner's files;
``push_map.csv`` (one row per case); ``results.json`` (per cell the impulses and
the hand's gain in percent, and the same as arrays [distance][direction][phase]);
``push_map_heatmaps.png`` (impulse without, with, and gain, direction x phase,
one row per distance) and ``push_map_polar.png`` (phase-mean impulse and gain
over the push direction, one panel per distance).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.experiments import push_recovery as pr
from drake_handmpc.sweeps import (
    add_executor_arguments,
    push,
    push_protocol,
    push_tables,
    save_figure,
)

DEFAULT_DIRECTIONS_DEG = tuple(float(a) for a in range(0, 360, 45))
"""Push directions, degrees from +x toward +y (90: toward the wall)."""

DEFAULT_PHASES = tuple(round(0.1 * i, 10) for i in range(10))
"""Push onsets, fractions of the stride."""

WORKER = push.WORKER


def add_arguments(parser: argparse.ArgumentParser) -> None:
    pr.add_push_arguments(parser, default_plant="lipm",
                          default_distances=push_protocol.RECOVERY_STEP_LABELS,
                          default_phases=DEFAULT_PHASES, default_out="out/push_map",
                          default_baselines="strongest")
    from drake_handmpc.core.validation import finite_float_arg

    parser.add_argument("--directions", type=finite_float_arg, nargs="+",
                        default=list(DEFAULT_DIRECTIONS_DEG), metavar="DEG",
                        help="push directions in degrees from +x toward +y (90: toward the "
                             "wall); default 0 45 ... 315")
    add_executor_arguments(parser)


def sweep_cases(args) -> list[push.PushRecoveryCase]:
    """The push-map grid: distances x directions x phases x hand on/off."""
    if not args.directions:
        raise ConfigError("--directions must name at least one push direction")
    angles = sorted({float(a) % 360.0 for a in args.directions})
    return pr.cases_from_args(args, [push.direction_from_angle(a) for a in angles])


def _axis_index(values, value) -> int:
    matches = [i for i, v in enumerate(values) if abs(v - value) < 1e-6]
    if len(matches) != 1:
        raise ValueError(f"value {value!r} is not on the axis {values!r}")
    return matches[0]


def summarize(records, cases) -> dict:
    """The results.json document (pure; prints nothing).

    ``maps`` holds (distance, direction, phase) arrays as nested lists, None
    where a case failed or is missing: ``max_impulse_without_hand_ns``,
    ``max_impulse_with_hand_ns``, ``improvement_percent``.
    """
    cells = push_tables.pair_cells(records)
    distances = sorted({c.recovery_steps for c in cases})
    angles = sorted({push_tables.push_angle_deg(c.push_direction_xy) for c in cases})
    phases = sorted({c.gait_phase for c in cases})
    shape = (len(distances), len(angles), len(phases))
    maps = {name: np.full(shape, np.nan) for name in (
        "max_impulse_without_hand_ns", "max_impulse_with_hand_ns", "improvement_percent")}
    for cell in cells:
        index = (distances.index(cell["recovery_steps"]),
                 _axis_index(angles, cell["push_angle_deg"]),
                 _axis_index(phases, cell["gait_phase"]))
        for name, side in (("max_impulse_without_hand_ns", "without_hand"),
                           ("max_impulse_with_hand_ns", "with_hand")):
            if cell[side] and cell[side]["max_impulse_ns"] is not None:
                maps[name][index] = cell[side]["max_impulse_ns"]
        if cell["improvement_percent"] is not None:
            maps["improvement_percent"][index] = cell["improvement_percent"]

    def as_lists(array):
        return [[[None if np.isnan(v) else float(v) for v in row] for row in plane]
                for plane in array]

    per_distance = []
    for i, k in enumerate(distances):
        without = maps["max_impulse_without_hand_ns"][i]
        with_hand = maps["max_impulse_with_hand_ns"][i]
        both = ~np.isnan(without) & ~np.isnan(with_hand)
        mean_without = float(np.mean(without[both])) if both.any() else None
        mean_with = float(np.mean(with_hand[both])) if both.any() else None
        per_distance.append({
            "recovery_steps": k,
            "wall_y_m": push_protocol.wall_y_for_recovery_steps(k),
            "n_cells_complete": int(both.sum()),
            "mean_max_impulse_without_hand_ns": mean_without,
            "mean_max_impulse_with_hand_ns": mean_with,
            "improvement_of_means_percent": push_tables.improvement_percent(mean_with,
                                                                            mean_without),
        })
    failed = [r for r in records if r["status"] != "ok"]
    return {
        "command": "push-map",
        "settings": push_tables.grid_settings(cases),
        "improvement_definition": "100 (with - without) / without, of the max recoverable "
                                  "impulse (N s)",
        "axes": {"recovery_steps": distances, "push_angle_deg": angles, "gait_phase": phases},
        "n_cases": len(cases),
        "n_recorded": len(records),
        "n_failed": len(failed),
        "failed": [{"case": r["case"], "error": push_tables.cell_side(r)["error"]} for r in failed],
        "maps": {name: as_lists(array) for name, array in maps.items()},
        "per_distance": per_distance,
        "cells": cells,
    }


def _grid(summary, name) -> np.ndarray:
    return np.array([[[np.nan if v is None else v for v in row] for row in plane]
                     for plane in summary["maps"][name]], dtype=float)


def plot_heatmaps(summary: dict, path: Path) -> None:
    """Impulse without, with the hand and the gain (%), direction x phase, a row per distance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes_info = summary["axes"]
    without = _grid(summary, "max_impulse_without_hand_ns")
    with_hand = _grid(summary, "max_impulse_with_hand_ns")
    gain = _grid(summary, "improvement_percent")
    n_rows = len(axes_info["recovery_steps"])
    fig, axes = plt.subplots(n_rows, 3, figsize=(14, 3.2 * n_rows + 0.6), squeeze=False)
    finite = np.concatenate([without[np.isfinite(without)], with_hand[np.isfinite(with_hand)]])
    vmax = float(finite.max()) if finite.size else 1.0
    finite_gain = gain[np.isfinite(gain)]
    gain_span = float(np.abs(finite_gain).max()) if finite_gain.size else 1.0
    gain_span = max(gain_span, 1.0)
    phases, angles = axes_info["gait_phase"], axes_info["push_angle_deg"]
    for row, k in enumerate(axes_info["recovery_steps"]):
        panels = ((without[row], "without hand (N s)", "viridis", 0.0, vmax),
                  (with_hand[row], "with hand (N s)", "viridis", 0.0, vmax),
                  (gain[row], "hand's gain (%)", "RdBu", -gain_span, gain_span))
        for col, (data, label, cmap, lo, hi) in enumerate(panels):
            ax = axes[row, col]
            image = ax.imshow(np.ma.masked_invalid(data), origin="lower", aspect="auto",
                              cmap=cmap, vmin=lo, vmax=hi)
            ax.set_xticks(range(len(phases)), [f"{p:g}" for p in phases], fontsize=7)
            ax.set_yticks(range(len(angles)), [f"{a:g}" for a in angles], fontsize=7)
            ax.set_title(f"{k} recovery step(s): {label}", fontsize=9)
            if col == 0:
                ax.set_ylabel("push direction (deg, 90 = toward wall)")
            if row == n_rows - 1:
                ax.set_xlabel("gait phase at push onset")
            fig.colorbar(image, ax=ax)
    fig.suptitle(f"push-map ({summary['settings']['plant']}): max recoverable impulse, push "
                 f"{summary['settings']['push_duration_s']:g} s; blank = failed case")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)


def plot_polar(summary: dict, path: Path) -> None:
    """Phase-mean impulse (with, without) and gain over the push direction, per distance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes_info = summary["axes"]
    angles = np.radians(axes_info["push_angle_deg"] + axes_info["push_angle_deg"][:1])
    without = _grid(summary, "max_impulse_without_hand_ns")
    with_hand = _grid(summary, "max_impulse_with_hand_ns")
    gain = _grid(summary, "improvement_percent")
    distances = axes_info["recovery_steps"]
    fig, axes = plt.subplots(2, len(distances), subplot_kw={"projection": "polar"},
                             figsize=(max(6.0, 4.6 * len(distances)), 9), squeeze=False)

    def phase_mean(array):
        with np.errstate(all="ignore"):
            counts = np.sum(np.isfinite(array), axis=1)
            means = np.where(counts > 0, np.nansum(array, axis=1) / np.maximum(counts, 1),
                             np.nan)
        return np.concatenate([means, means[:1]])

    for col, k in enumerate(distances):
        ax = axes[0, col]
        ax.plot(angles, phase_mean(without[col]), "o--", color="tab:gray", label="without hand")
        ax.plot(angles, phase_mean(with_hand[col]), "o-", color="tab:blue", label="with hand")
        ax.set_title(f"{k} recovery step(s): impulse (N s)", fontsize=9)
        ax.legend(loc="upper left", bbox_to_anchor=(-0.15, 1.12), fontsize=7)
        ax = axes[1, col]
        values = phase_mean(gain[col])
        ax.plot(angles, values, "o-", color="tab:red")
        if np.isfinite(values).any():
            # A radial axis starting at the most negative gain keeps a loss visible.
            ax.set_ylim(min(0.0, float(np.nanmin(values))), max(1.0, float(np.nanmax(values))))
        ax.set_title(f"{k} recovery step(s): hand's gain (%)", fontsize=9)
    fig.suptitle("mean over the gait phases, by push direction\n(90 deg: toward the wall)",
                 fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
    plt.close(fig)


def run(args) -> int:
    summary, out, code = pr.run_push_cases_cli(args, sweep_cases, "push-map", summarize,
                                               "push_map.csv")
    if summary is None:
        return code
    plot_heatmaps(summary, out / "push_map_heatmaps.png")
    plot_polar(summary, out / "push_map_polar.png")
    for d in summary["per_distance"]:
        gain = d["improvement_of_means_percent"]
        print(f"{d['recovery_steps']} recovery step(s), wall y {d['wall_y_m']:.2f} m: mean max "
              f"impulse without {pr.show(d['mean_max_impulse_without_hand_ns'], '.2f')} N s, "
              f"with {pr.show(d['mean_max_impulse_with_hand_ns'], '.2f')} N s, gain "
              f"{pr.show(gain, '+.0f')} % over {d['n_cells_complete']} cell(s)")
    return pr.finish_push_cases_cli(
        summary, out, "results.json, push_map.csv, push_map_heatmaps.png, push_map_polar.png")
