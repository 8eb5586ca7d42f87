"""The tables a push sweep's records give: hand on/off pairs, CSV rows, results.json.

``push-sweep`` and ``push-map`` write these from the records of
:func:`drake_handmpc.sweeps.push.max_impulse_worker`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from drake_handmpc.running import push_limits
from drake_handmpc.sweeps.push import PushRecoveryCase
from drake_handmpc.sweeps.push_protocol import (
    REAL_POLYGON_SCALE,
    lateral_step_gain_m,
    stride_duration_s,
)


def improvement_percent(with_hand: float | None, without_hand: float | None) -> float | None:
    """``100 (with - without) / without``; None when either is missing or without <= 0."""
    if with_hand is None or without_hand is None or not without_hand > 0.0:
        return None
    return 100.0 * (with_hand - without_hand) / without_hand


def pair_cells(records: Sequence[dict]) -> list[dict]:
    """Pairs the with-hand and without-hand records of each cell of a sweep.

    A cell is (recovery_steps, wall_y_m, gait_phase, push_start_s, push
    direction); the rest of a case (bisection settings, seed) is the same for
    every case of one sweep.

    Args:
        records: the runner's records (``SweepResults.records``), ok or failed.

    Returns:
        One dict per cell, sorted by (recovery_steps, direction angle, gait_phase):
        the cell's fields, ``push_angle_deg``, ``with_hand`` and ``without_hand``
        (each :func:`cell_side` or None when that case is missing) and
        ``improvement_percent`` (of the max impulse recovered within limits; None
        unless both are ok and the without-hand impulse is > 0) and
        ``survived_improvement_percent`` (the same for the survived-at-all bracket).
    """
    cells: dict[tuple, dict] = {}
    for record in records:
        case = PushRecoveryCase.from_params(record["case"])
        direction = tuple(float(v) for v in case.push_direction_xy)
        key = (case.recovery_steps, case.wall_y_m, case.gait_phase, direction)
        cell = cells.setdefault(key, {
            "recovery_steps": case.recovery_steps,
            "wall_y_m": case.wall_y_m,
            "gait_phase": case.gait_phase,
            "push_start_s": case.push_start_s,
            "push_direction_xy": list(direction),
            "push_angle_deg": push_angle_deg(direction),
            "with_hand": None,
            "without_hand": None,
            "without_hand_paper": None,
        })
        cell[side_of_case(case)] = cell_side(record)
    out = []
    for key in sorted(cells, key=lambda k: (k[0], push_angle_deg(k[3]), k[2])):
        out.append(set_cell_gains(cells[key]))
    return out


def set_cell_gains(cell: dict) -> dict:
    """Sets a cell's gains of the hand over both baselines, in both brackets (None where
    a side is missing or failed); returns the cell."""
    with_hand = cell["with_hand"]
    for side, name in (("without_hand", "improvement_percent"),
                       ("without_hand_paper", "improvement_over_paper_baseline_percent")):
        without = cell[side]
        cell[name] = improvement_percent(
            with_hand["max_impulse_ns"] if with_hand else None,
            without["max_impulse_ns"] if without else None,
        )
        cell[f"survived_{name}"] = improvement_percent(
            with_hand["survived_max_impulse_ns"] if with_hand else None,
            without["survived_max_impulse_ns"] if without else None,
        )
    return cell


def side_of_case(case: PushRecoveryCase) -> str:
    """Which side of its cell a case is: ``with_hand``; ``without_hand`` (the strongest
    stepping-only baseline: no hand, Stage 1 on the real foot, ``stage1_polygon`` "real");
    ``without_hand_paper`` (the paper-like baseline: no hand, the conservative polygon)."""
    if case.hand_enabled:
        return "with_hand"
    return "without_hand" if case.stage1_polygon == "real" else "without_hand_paper"


def push_angle_deg(direction_xy) -> float:
    """Angle of a push direction from +x toward +y in [0, 360), degrees (90: toward the wall)."""
    x, y = (float(v) for v in direction_xy)
    return round(math.degrees(math.atan2(y, x)) % 360.0, 9) % 360.0


def survived_bracket(result: dict) -> dict:
    """The survived-at-all bracket of a :func:`~drake_handmpc.sweeps.push.find_max_impulse`
    result, with every run of the case counted.

    The two brackets share their runs, and the survived bisection runs first: the
    within-limits bisection may then run a push between the survived maximum and the
    first fall (the within maximum is always below every failing push of the case, a fall
    included). A run within the limits did not fall, so where the within-limits maximum is
    the larger, it is the survived maximum too (``from_within_run`` True, its run the
    ``at_max``); the first fall is unchanged.
    """
    within, survived = result["within_limits"], result["survived"]
    if within["max_force_n"] <= survived["max_force_n"]:
        return {**survived, "from_within_run": False}
    return {**survived, "max_force_n": within["max_force_n"],
            "max_impulse_ns": within["max_impulse_ns"], "at_max": within["at_max"],
            "from_within_run": True}


def cell_side(record: dict) -> dict:
    """The part of a runner record a results table needs: both brackets and their limit
    reasons (or the error).

    ``max_impulse_ns`` / ``max_force_n`` / ``censored`` / ``limit_reason`` are the
    recovered-within-limits bracket (:mod:`drake_handmpc.running.push_limits`), the one
    every gain uses; ``survived_*`` and ``fall_limit_reason`` the survived-at-all bracket
    beside it. ``at_max_hand_force_ratio``: the largest true normal hand force over its
    candidate's limit in the run at the within-limits maximum (None without contact).
    """
    if record["status"] != "ok":
        error = record.get("error") or {}
        return {"status": "failed", "max_impulse_ns": None, "max_force_n": None,
                "censored": None, "n_simulations": None, "limit_reason": None,
                "survived_max_impulse_ns": None, "survived_max_force_n": None,
                "survived_censored": None, "survived_from_within_run": None,
                "fall_limit_reason": None,
                "error": f"{error.get('type', '?')}: {error.get('message', '')}"}
    result = record["result"]
    within, survived = result["within_limits"], survived_bracket(result)
    at_max = within["at_max"]
    return {
        "status": "ok",
        "max_impulse_ns": within["max_impulse_ns"],
        "max_force_n": within["max_force_n"],
        "first_failure_force_n": within["first_failure_force_n"],
        "censored": within["censored"],
        "limit_reason": within["limit_reason"],
        "survived_max_impulse_ns": survived["max_impulse_ns"],
        "survived_max_force_n": survived["max_force_n"],
        "first_fall_force_n": survived["first_fall_force_n"],
        "survived_censored": survived["censored"],
        # The survived maximum is the within-limits bisection's run (survived_bracket).
        "survived_from_within_run": survived["from_within_run"],
        "fall_limit_reason": survived["limit_reason"],
        "n_simulations": result["n_simulations"],
        "steps_toward_wall": at_max["steps_toward_wall"],
        "contact_time_s": at_max["contact_time_s"],
        "chosen_contact": at_max["chosen_contact"],
        "at_max_hand_force_ratio": at_max["signals"]["hand_force_ratio_max"],
        # At the within-limits maximum: the hand's touches and planned contacts, and its
        # Stage-1 plans made on mpc.out_of_reach_polygon_scale's polygon.
        "at_max_touches": at_max["signals"]["touches"],
        "at_max_contact_episodes": at_max["signals"]["contact_episodes"],
        "at_max_out_of_reach_plans": at_max["signals"]["out_of_reach_plans"],
        # Its smallest arm-to-surface gap, m (humanoid; None on the reduced model).
        "at_max_arm_surface_gap_m": at_max["signals"]["arm_surface_gap_min_m"],
        "footsteps": at_max["footsteps"],
        "non_monotonic": within["non_monotonic"],
        "survived_non_monotonic": survived["non_monotonic"],
        "steps_toward_wall_at_first_fall": (survived["at_failure"] or {}).get(
            "steps_toward_wall"),
        # The humanoid's bodies touching at the smallest failing run's fall (a body
        # contact), e.g. ["head"]: None when censored or for another fall.
        "fall_bodies_at_first_fall": (survived["at_failure"] or {"signals": {}})[
            "signals"].get("fall_bodies"),
        "error": None,
    }


CSV_COLUMNS = (
    "case_id", "status", "plant", "recovery_steps", "wall_y_m", "gait_phase", "push_start_s",
    "push_angle_deg", "push_direction_x", "push_direction_y", "push_duration_s", "hand_enabled",
    "stage1_polygon", "seed", "max_force_n", "max_impulse_ns", "first_failure_force_n",
    "censored", "limit_reason", "survived_max_force_n", "survived_max_impulse_ns",
    "first_fall_force_n", "survived_censored", "fall_limit_reason", "force_tol_n",
    "n_simulations", "non_monotonic", "survived_non_monotonic", "steps_toward_wall",
    "steps_toward_wall_at_first_fall", "contact_time_s", "chosen_contact",
    "at_max_hand_force_ratio", "error",
)
"""The CSV's columns: the within-limits bracket first, the survived-at-all one beside it."""


BRACKET_COLUMNS = (
    "max_force_n", "max_impulse_ns", "first_failure_force_n", "censored", "limit_reason",
    "survived_max_force_n", "survived_max_impulse_ns", "first_fall_force_n",
    "survived_censored", "fall_limit_reason", "n_simulations", "non_monotonic",
    "survived_non_monotonic", "steps_toward_wall", "steps_toward_wall_at_first_fall",
    "contact_time_s", "chosen_contact", "at_max_hand_force_ratio", "error",
)
"""The CSV columns that come from :func:`cell_side`."""


def case_rows(records: Sequence[dict]) -> list[dict]:
    """One flat row per case (the CSV), sorted like :func:`pair_cells`, without hand first."""
    rows = []
    for record in records:
        case = PushRecoveryCase.from_params(record["case"])
        side = cell_side(record)
        rows.append({
            "case_id": record["case_id"],
            "status": record["status"],
            "plant": case.plant,
            "recovery_steps": case.recovery_steps,
            "wall_y_m": case.wall_y_m,
            "gait_phase": case.gait_phase,
            "push_start_s": case.push_start_s,
            "push_angle_deg": push_angle_deg(case.push_direction_xy),
            "push_direction_x": case.push_direction_xy[0],
            "push_direction_y": case.push_direction_xy[1],
            "push_duration_s": case.push_duration_s,
            "hand_enabled": case.hand_enabled,
            "stage1_polygon": case.stage1_polygon,
            "seed": case.seed,
            "force_tol_n": case.force_tol_n,
            **{key: side.get(key) for key in CSV_COLUMNS if key in BRACKET_COLUMNS},
        })
    rows.sort(key=lambda r: (r["recovery_steps"], r["push_angle_deg"], r["gait_phase"],
                             r["hand_enabled"], r["stage1_polygon"]))
    return rows


def write_csv(path, rows: Sequence[dict]) -> None:
    """Writes :func:`case_rows` to ``path`` (empty fields for None), atomically and under
    the sweep folder's lock."""
    import csv

    from drake_handmpc.sweeps.results import write_derived

    def write(temporary):
        with open(temporary, "w", newline="", encoding="utf-8") as stream:
            writer = csv.DictWriter(stream, fieldnames=list(CSV_COLUMNS))
            writer.writeheader()
            for row in rows:
                writer.writerow({k: ("" if row[k] is None else row[k]) for k in CSV_COLUMNS})

    write_derived(path, write)


def write_json(path, document) -> None:
    """Writes ``document`` as indented JSON, atomically (temporary file, then rename) and
    under the sweep folder's lock."""
    import json

    from drake_handmpc.sweeps.results import write_derived

    text = json.dumps(document, indent=2, allow_nan=False) + "\n"
    write_derived(path, lambda temporary: temporary.write_text(text, encoding="utf-8"))


def mean_or_none(values) -> float | None:
    """The mean of the values that are not None; None when there are none."""
    present = [float(v) for v in values if v is not None]
    return float(np.mean(present)) if present else None


def grid_settings(cases: Sequence[PushRecoveryCase]) -> dict:
    """The settings every case of a grid shares, for results.json."""
    first = cases[0]
    return {
        "plant": first.plant,
        "push_duration_s": first.push_duration_s,
        "force_min_n": first.force_min_n,
        "force_max_n": first.force_max_n,
        "force_tol_n": first.force_tol_n,
        "settle_s": sorted({case.settle_s for case in cases}),
        "wall_side": first.wall_side,
        "real_polygon_scale": REAL_POLYGON_SCALE,
        "monotonic_grid_points": first.monotonic_grid_points,
        "foot_clearance_m": first.foot_clearance_m,
        "mu": first.mu,
        "stage1": first.stage1,
        "overrides": first.overrides,
        "hand_polygon": next((case.stage1_polygon for case in cases if case.hand_enabled),
                             None),
        "seed": first.seed,
        "lateral_step_gain_m": lateral_step_gain_m(),
        "stride_duration_s": stride_duration_s(),
        "wall_distance_rule": "wall_y_m = nominal_step_width/2 + foot_clearance + k * "
                              "(max_step_width - min_step_width)",
        "gait_phase_rule": "push_start_s = (first lift-off of the wall-side foot) + "
                           "gait_phase * 2 (single_support_s + double_support_s)",
        "settle_rule": "each run lasts until 1.0 s after the wall-side foot's second "
                       "touchdown after the push's end",
        "baselines": "without_hand: no hand, Stage 1 on the real foot scaled by "
                     f"{REAL_POLYGON_SCALE} (the strongest stepping-only baseline, the "
                     "headline gains' reference); without_hand_paper: no hand, Stage 1 on "
                     "the conservative polygon (paper-like)",
        "bisection": "largest survived force on [force_min_n, force_max_n] to force_tol_n "
                     "(sweeps.push.bisect_max_force), then monotonic_grid_points pushes "
                     "evenly spaced below it; a failing grid push marks the cell "
                     "non_monotonic and the bracket is bisected again below the lowest "
                     "failing push; censored = the ceiling itself was survived; the two "
                     "brackets share their runs, and the survived maximum counts the "
                     "within-limits bisection's runs too (survived_from_within_run)",
        "recovery_rule": (
            "recovered within limits = no fall, the true normal hand force at most "
            f"{push_limits.HAND_FORCE_LIMIT_RATIO:g}x its chosen candidate's max_normal_force"
            f", slip on at most {100 * push_limits.MAX_SLIP_FRACTION:g} % of the loaded "
            "contact samples and, on the humanoid, every arm link at least "
            f"{push_limits.ARM_SURFACE_GAP_MIN_M:g} m outside every surface "
            "(running.push_limits.recovery_verdict); max_impulse_ns is that "
            "bracket, survived_max_impulse_ns the survived-at-all one"),
        "limit_reasons": ("what failed first in the smallest failing run of each bracket "
                          "(running.push_limits.classify_limit): " + ", ".join(
                              push_limits.LIMIT_REASONS)),
        "fall_definition": ("lipm: LipmPlant's latched capture-point criterion (closed-loop "
                            "summary 'fell')" if first.plant == "lipm" else
                            "humanoid: drake_handmpc.stations.falls"),
    }


def _reason_counts(cells, side: str, key: str) -> dict:
    """How many of the cells' ``side`` gave each limit reason (``key`` of :func:`cell_side`)."""
    counts: dict[str, int] = {}
    for cell in cells:
        reason = cell[side].get(key) if cell[side] else None
        if reason is not None:
            counts[reason] = counts.get(reason, 0) + 1
    return dict(sorted(counts.items()))


def per_distance_rows(cells: Sequence[dict]) -> list[dict]:
    """``results.json``'s ``per_distance`` from its cells (:func:`pair_cells`): per wall
    distance, over the phases where both the hand's case and the strongest baseline
    finished, the means and gains of both brackets, the paper-like baseline's beside
    them, the no-hand stepping, the non-monotonic cells and the limit reasons (see
    ``push-sweep``'s ``summarize``)."""
    from drake_handmpc.sweeps.push_protocol import PAPER_IMPROVEMENT_PERCENT

    per_distance = []
    for k in sorted({cell["recovery_steps"] for cell in cells}):
        mine = [c for c in cells if c["recovery_steps"] == k]
        complete = [c for c in mine if c["with_hand"] and c["without_hand"]
                    and c["with_hand"]["status"] == "ok" and c["without_hand"]["status"] == "ok"]
        row = {"recovery_steps": k, "wall_y_m": mine[0]["wall_y_m"], "n_phases": len(mine),
               "n_phases_complete": len(complete)}
        for prefix, key, gain in (("", "max_impulse_ns", "improvement_percent"),
                                  ("survived_", "survived_max_impulse_ns",
                                   "survived_improvement_percent")):
            mean_with = mean_or_none(c["with_hand"][key] for c in complete)
            mean_without = mean_or_none(c["without_hand"][key] for c in complete)
            row[f"{prefix}mean_max_impulse_without_hand_ns"] = mean_without
            row[f"{prefix}mean_max_impulse_with_hand_ns"] = mean_with
            row[f"{prefix}improvement_of_means_percent"] = improvement_percent(
                mean_with, mean_without)
            row[f"{prefix}mean_improvement_percent"] = mean_or_none(
                c[gain] for c in complete)
        paper_complete = [c for c in complete if c["without_hand_paper"]
                          and c["without_hand_paper"]["status"] == "ok"]
        mean_with_paper_cells = mean_or_none(
            c["with_hand"]["max_impulse_ns"] for c in paper_complete)
        mean_paper = mean_or_none(c["without_hand_paper"]["max_impulse_ns"]
                                              for c in paper_complete)
        survived_mean_with_paper_cells = mean_or_none(
            c["with_hand"]["survived_max_impulse_ns"] for c in paper_complete)
        survived_mean_paper = mean_or_none(
            c["without_hand_paper"]["survived_max_impulse_ns"] for c in paper_complete)
        row.update({
            "mean_max_impulse_with_hand_all_phases_ns": mean_or_none(
                c["with_hand"]["max_impulse_ns"] for c in mine
                if c["with_hand"] and c["with_hand"]["status"] == "ok"),
            "n_phases_complete_paper_baseline": len(paper_complete),
            "mean_max_impulse_without_hand_paper_ns": mean_paper,
            "improvement_over_paper_baseline_of_means_percent":
                improvement_percent(mean_with_paper_cells, mean_paper),
            "survived_mean_max_impulse_without_hand_paper_ns": survived_mean_paper,
            "survived_improvement_over_paper_baseline_of_means_percent":
                improvement_percent(survived_mean_with_paper_cells,
                                                survived_mean_paper),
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
            "limit_reasons_without_hand": _reason_counts(complete, "without_hand",
                                                         "limit_reason"),
            "limit_reasons_with_hand": _reason_counts(complete, "with_hand", "limit_reason"),
            "fall_limit_reasons_without_hand": _reason_counts(complete, "without_hand",
                                                              "fall_limit_reason"),
            "fall_limit_reasons_with_hand": _reason_counts(complete, "with_hand",
                                                           "fall_limit_reason"),
            "paper_improvement_percent": PAPER_IMPROVEMENT_PERCENT.get(k),
        })
        per_distance.append(row)
    return per_distance
