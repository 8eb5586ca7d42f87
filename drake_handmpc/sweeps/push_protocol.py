"""The push protocol of ``push-sweep`` (the paper's Fig. 4): which wall distances allow how
many recovery steps, what a gait phase is on both plants, how long a run lasts, and how a
logged run's steps toward the wall are counted and recorded, and the bisection on force.
The cases and their runs are :mod:`drake_handmpc.sweeps.push`.

Wall distance -> recovery steps before hand contact
    The wall is the plane ``y = wall_y_m`` on the robot's left and footstep
    centres keep ``y <= wall_y_m - foot_clearance_m`` (the no-step half-plane,
    0.35 m as in the paper). The left foot starts at ``y0 =
    nominal_step_width_m / 2``. One stride (the right foot stepping in to the
    minimum width, then the left foot out to the maximum width) moves the
    wall-side foot toward the wall by at most the lateral step gain
    ``g = max_step_width_m - min_step_width_m`` (0.4 - 0.15 = 0.25 m with the
    default gait). A wall that allows ``k`` recovery steps before the hand must
    take over puts the half-plane exactly ``k`` full lateral steps from the
    nominal left foot::

        wall_y_m(k) = y0 + foot_clearance_m + k g        # 0.45, 0.70, 0.95 m

    so ``k = 0`` leaves the left foot no room toward the wall at all, and the
    ``k``-th full step ends on the half-plane. :func:`recovery_steps_allowed`
    inverts it (floor). A *recovery step toward the wall* in a logged run is a
    touchdown that moves the left foot at least ``g / 2`` toward the wall
    (:func:`count_steps_toward_wall`); the tests check both against a pushed run.

Gait phase (one definition on both plants)
    ``gait_phase`` in [0, 1) is the fraction of one stride (two steps,
    ``2 (single_support_s + double_support_s)`` = 2.2 s) elapsed at push onset,
    counted from the first lift-off of the *wall-side* foot
    (:func:`drake_handmpc.walking.gait.stride_phase_time_s`): phase 0 is the
    wall-side foot's lift-off, 1.0 / 2.2 = 0.4545 its touchdown (double support
    until 0.5), 0.5 the other foot's lift-off, so the wall-side foot swings for
    phases in [0, 0.4545) and stands for the rest. The reduced model's wall is on
    its left and its left foot stands first, so its phase origin is its second
    lift-off (2.1 s); the shipped humanoid scenario's wall is on its right and its
    right foot lifts first (1.0 s). The same phase is the same foot state on both.

The protocol (``push-sweep``'s default)
    - Pushes toward the wall for a fixed ``push_duration_s`` = 0.1 s at 5 gait
      phases 0, 0.2, 0.4, 0.6, 0.8: the wall-side foot swings at 0, 0.2 and 0.4
      (the far foot stands), stands at 0.6 and 0.8 (the far foot swings).
    - Walls allowing 0 / 1 / 2 recovery steps (0.45 / 0.70 / 0.95 m), footsteps
      kept 0.35 m from the wall face.
    - A run lasts until ``JUDGED_AFTER_LAST_STEP_S`` (1.0 s) after the second
      touchdown of the wall-side foot after the push ends
      (:func:`protocol_settle_s`), so two wall-side steps can follow the push.
    - Three cases per cell: with the hand (Stage 1 plans with the conservative
      polygon, the hand's trigger), the strongest stepping-only baseline (no hand,
      Stage 1 plans with the real foot scaled by ``REAL_POLYGON_SCALE`` = 0.9, a
      stated margin of 6 mm laterally and 11 mm fore-aft on the 0.22 x 0.12 m foot)
      and the paper-like baseline (no hand, the conservative polygon).
    - Bisection on the force (:func:`bisect_max_force`) from 0 N to ``force_max_n``
      down to ``force_tol_n``; then the pushes of a coarse grid of
      ``monotonic_grid_points`` forces evenly spaced below the bracket are run
      too. A grid push that falls below the bisection's answer makes the cell
      *non-monotonic* (a harder push was recovered): the bracket is then moved
      below the lowest failing push and bisected again there, and the cell says
      so (``non_monotonic``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from drake_handmpc.core.config import GaitConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_nonnegative_int,
    require_positive,
    require_positive_int,
)
from drake_handmpc.environment.surface import FOOT_CLEARANCE_M
from drake_handmpc.sweeps.cases import SweepError
from drake_handmpc.walking import gait as gait_clock

PLANTS = ("lipm", "humanoid")
"""The closed loops a case can run on."""

RECOVERY_STEP_LABELS = (0, 1, 2)
"""The paper's three wall distances, by the recovery steps they allow before hand contact."""


TOWARD_WALL_XY = (0.0, 1.0)
"""Unit push direction toward the wall (the wall is on the robot's left, +y)."""

PAPER_IMPROVEMENT_PERCENT = {0: 233.0, 1: 156.0, 2: 13.0}
"""The paper's gain in max recoverable impulse with the hand, per recovery-step label (Fig. 4)."""

REAL_POLYGON_SCALE = 0.9
"""``mpc.support_polygon_scale`` of the strongest stepping-only baseline: Stage 1 plans with
the real foot box scaled by 0.9 about its centre (a margin of 6 mm laterally and 11 mm
fore-aft on the reduced model's 0.22 x 0.12 m foot)."""

STAGE1_POLYGONS = ("conservative", "real")
"""What Stage 1 keeps the ZMP in: the configured conservative polygon (the hand's trigger,
``support_polygon_scale`` 0.1 by default), or the real foot with the margin of
``REAL_POLYGON_SCALE``."""

JUDGED_AFTER_LAST_STEP_S = 1.0
"""A run lasts this long past the second wall-side touchdown after the push, s."""

WALL_SIDE_STEPS_AFTER_PUSH = 2
"""Wall-side touchdowns after the push that every run's window holds."""

MONOTONIC_GRID_POINTS = 4
"""Forces of the coarse grid below the bisection's bracket that every cell also runs."""

STEP_LIMIT_TOLERANCE_M = 0.005
"""A footstep within this distance of a width limit or of the no-step half-plane is at it, m."""


# --------------------------------------------------------------------------- geometry


def lateral_step_gain_m(gait: GaitConfig | None = None) -> float:
    """The most one stride moves the wall-side foot toward the wall, m.

    ``max_step_width_m - min_step_width_m``: the far foot steps in to the
    minimum width, the wall-side foot steps out to the maximum width.
    """
    gait = (gait or GaitConfig()).validate()
    gain = gait.max_step_width_m - gait.min_step_width_m
    if gain <= 0.0:
        raise ConfigError(
            f"gait.max_step_width_m - gait.min_step_width_m = {gain!r} m must be > 0: "
            "the feet could never step toward the wall"
        )
    return gain


def wall_y_for_recovery_steps(recovery_steps: int, gait: GaitConfig | None = None,
                              foot_clearance_m: float = FOOT_CLEARANCE_M) -> float:
    """The wall face y (m) that allows ``recovery_steps`` full lateral steps before the hand.

    ``nominal_step_width_m / 2 + foot_clearance_m + recovery_steps * g`` (see the
    module docstring); with the defaults 0.45, 0.70 and 0.95 m for 0, 1, 2.

    Args:
        recovery_steps: the label k, an integer >= 0.
        gait: the gait (its step-width limits and nominal stance), default GaitConfig().
        foot_clearance_m: footstep distance kept from the wall, m.
    """
    k = require_nonnegative_int("recovery_steps", recovery_steps)
    gait = (gait or GaitConfig()).validate()
    clearance = require_nonnegative("foot_clearance_m", foot_clearance_m)
    return 0.5 * gait.nominal_step_width_m + clearance + k * lateral_step_gain_m(gait)


def recovery_steps_allowed(wall_y_m: float, gait: GaitConfig | None = None,
                           foot_clearance_m: float = FOOT_CLEARANCE_M) -> int:
    """How many full lateral steps toward the wall fit before the no-step half-plane.

    The inverse of :func:`wall_y_for_recovery_steps` (rounded down; 1 um of slack
    so that the exact distances map back to their labels).

    Raises:
        ConfigError: the wall is closer than the clearance to the nominal left foot
            (the initial stance itself would violate the half-plane).
    """
    gait = (gait or GaitConfig()).validate()
    wall_y = require_finite_scalar("wall_y_m", wall_y_m)
    clearance = require_nonnegative("foot_clearance_m", foot_clearance_m)
    room = wall_y - clearance - 0.5 * gait.nominal_step_width_m
    if room < -1e-6:
        raise ConfigError(
            f"wall_y_m={wall_y_m!r} leaves the nominal left foot (y = "
            f"{0.5 * gait.nominal_step_width_m!r} m) inside the {clearance!r} m clearance"
        )
    return int(math.floor(max(room, 0.0) / lateral_step_gain_m(gait) + 1e-6))


def stride_duration_s(gait: GaitConfig | None = None) -> float:
    """One stride (two steps) in seconds: the gait clock's (``walking.gait``)."""
    return gait_clock.stride_duration_s(gait)


def plant_wall_side(plant: str) -> str:
    """Which foot of ``plant`` is on the wall's side: ``"left"`` for the reduced model
    (its wall is at +y), the shipped ``default`` scenario's side for the humanoid (the
    case's +y is the wall's inward direction, :func:`case_scenario`)."""
    if plant not in PLANTS:
        raise ConfigError(f"plant={plant!r} must be one of {PLANTS}")
    if plant == "lipm":
        return "left"
    from drake_handmpc.environment import only_surface
    from drake_handmpc.scenarios.scenario import load_scenario

    scenario = load_scenario(scenario_name="default")
    normal = only_surface(scenario.surfaces, "wall").rotation_WA()[:2, 0]
    # The wall lies along -n from the robot; the robot's left is +y at zero yaw.
    return "left" if float(-normal[1]) > 0.0 else "right"


def push_start_for_phase(gait_phase: float, wall_side: str,
                         gait: GaitConfig | None = None) -> float:
    """Push onset (s) for a gait phase in [0, 1), counted from the first lift-off of the
    ``wall_side`` foot (see the module docstring); the gait clock's
    :func:`drake_handmpc.walking.gait.stride_phase_time_s`."""
    return gait_clock.stride_phase_time_s(gait_phase, wall_side, gait)


def protocol_settle_s(push_start_s: float, push_duration_s: float, wall_side: str,
                      gait: GaitConfig | None = None) -> float:
    """Simulated time after the push's end (s) that holds ``WALL_SIDE_STEPS_AFTER_PUSH``
    touchdowns of the wall-side foot and ``JUDGED_AFTER_LAST_STEP_S`` after the last."""
    end = require_nonnegative("push_start_s", push_start_s) + require_positive(
        "push_duration_s", push_duration_s)
    last = gait_clock.touchdowns_after_s(end, WALL_SIDE_STEPS_AFTER_PUSH, wall_side, gait)[-1]
    return last - end + JUDGED_AFTER_LAST_STEP_S


def count_steps_toward_wall(foot_state, gait: GaitConfig | None = None,
                            times_s=None, before_s: float | None = None) -> int:
    """Touchdowns that moved the left (wall-side) foot >= g/2 toward the wall (+y).

    Args:
        foot_state: (T, 6) logged LipmPlant ``foot_state`` rows (left xy, right
            xy in m, left/right on the ground as 0/1).
        gait: the gait whose lateral step gain g sets the threshold.
        times_s: (T,) sample times in s, needed with ``before_s``.
        before_s: count only footholds that changed before this time, s.
    """
    feet = require_finite_array("foot_state", foot_state, (None, 6))
    threshold = 0.5 * lateral_step_gain_m(gait)
    left_y = feet[:, 1]
    if before_s is not None:
        times = require_finite_array("times_s", times_s, (len(feet),))
        left_y = left_y[times < before_s]
    if len(left_y) < 2:
        return 0
    changes = np.diff(left_y)
    return int(np.sum(changes >= threshold))


def touchdowns_from_foot_state(times_s, foot_state) -> list[dict]:
    """The footholds of a logged reduced-model run: the initial two, then one per landing.

    Args:
        times_s: (T,) s. foot_state: (T, 6) ``LipmPlant`` rows (left xy, right xy in m,
            left/right on the ground as 0/1).

    Returns:
        ``[{"time_s", "side", "x_m", "y_m"}]`` in time order (sides "left" / "right"),
        the initial footholds at the first sample's time.
    """
    feet = require_finite_array("foot_state", foot_state, (None, 6))
    times = require_finite_array("times_s", times_s, (len(feet),))
    out = []
    for i, side in enumerate(("left", "right")):
        out.append({"time_s": float(times[0]), "side": side,
                    "x_m": float(feet[0, 2 * i]), "y_m": float(feet[0, 2 * i + 1])})
    for i, side in enumerate(("left", "right")):
        down = feet[:, 4 + i] > 0.5
        for j in np.flatnonzero(down[1:] & ~down[:-1]) + 1:
            out.append({"time_s": float(times[j]), "side": side,
                        "x_m": float(feet[j, 2 * i]), "y_m": float(feet[j, 2 * i + 1])})
    return sorted(out, key=lambda t: t["time_s"])


def touchdowns_from_soles(times_s, soles_W, toward_wall_xy, *, lift_m: float = 0.01) -> list[dict]:
    """The footholds of a logged humanoid run, in the case's frame (+y toward the wall).

    A foot is down while its sole is within ``lift_m`` of its lowest logged height; each
    down episode is one foothold at its mean position. ``toward_wall_xy``: the world unit
    vector the case's +y maps to (x stays x).

    Args:
        times_s: (T,) s. soles_W: (T, 2, 3) left and right sole positions in world, m.
    """
    soles = require_finite_array("soles_W", soles_W, (None, 2, 3))
    times = require_finite_array("times_s", times_s, (len(soles),))
    toward = require_finite_array("toward_wall_xy", toward_wall_xy, (2,))
    out = []
    for i, side in enumerate(("left", "right")):
        z = soles[:, i, 2]
        down = z <= float(np.min(z)) + lift_m
        edges = np.flatnonzero(np.diff(np.concatenate([[0], down.astype(int), [0]])))
        for start, stop in zip(edges[0::2], edges[1::2], strict=True):
            mean = np.mean(soles[start:stop, i, :2], axis=0)
            out.append({"time_s": float(times[start]), "side": side,
                        "x_m": float(mean[0]), "y_m": float(mean @ toward)})
    return sorted(out, key=lambda t: t["time_s"])


def touchdowns_from_log(log, toward_wall_xy) -> list[dict]:
    """The footholds of a logged run on either plant, in the case's frame (+y toward the
    wall): from the reduced plant's ``foot_state`` (:func:`touchdowns_from_foot_state`,
    its y mapped onto ``toward_wall_xy``) when the log has it, else from the humanoid's
    sole positions (:func:`touchdowns_from_soles`).

    Args:
        log: a :class:`~drake_handmpc.running.run_log.SimulationLog`.
        toward_wall_xy: the world unit vector the case's +y maps to (x stays x).
    """
    if log.foot_state is None:
        return touchdowns_from_soles(log.times_s, log.sole_positions, toward_wall_xy)
    toward = require_finite_array("toward_wall_xy", toward_wall_xy, (2,))
    out = touchdowns_from_foot_state(log.times_s, log.foot_state)
    for touchdown in out:
        touchdown["y_m"] = float(np.array([touchdown["x_m"], touchdown["y_m"]]) @ toward)
    return out


def stepping_record(touchdowns: list[dict], *, wall_side: str, wall_y_m: float,
                    foot_clearance_m: float, push_start_s: float,
                    contact_time_s: float | None, gait: GaitConfig | None = None) -> dict:
    """What the feet did after a push: the steps toward the wall and each step's limits.

    Args:
        touchdowns: footholds in the case's frame (+y toward the wall), time order, the
            first two the initial ones (:func:`touchdowns_from_foot_state`,
            :func:`touchdowns_from_soles`).
        wall_side: the wall-side foot, "left" or "right".
        wall_y_m, foot_clearance_m: the wall face and the footstep clearance, m.
        push_start_s: push onset, s. contact_time_s: the hand's first contact, s (None:
            none).

    Returns:
        ``steps_toward_wall`` (wall-side touchdowns before the hand's first contact that
        moved that foot at least g / 2 toward the wall, g = :func:`lateral_step_gain_m`),
        and ``footsteps``: every touchdown from the push on, ``{"time_s", "foot"
        ("wall" / "far"), "x_m", "y_m", "width_m" (lateral distance to the other foot),
        "at_max_width", "at_min_width", "at_wall_limit"}`` (within
        ``STEP_LIMIT_TOLERANCE_M`` of the gait's step widths or of the no-step
        half-plane ``y = wall_y_m - foot_clearance_m``).
    """
    gait = (gait or GaitConfig()).validate()
    threshold = 0.5 * lateral_step_gain_m(gait)
    limit = wall_y_m - foot_clearance_m
    tol = STEP_LIMIT_TOLERANCE_M
    last = {}
    steps = 0
    footsteps = []
    for touchdown in touchdowns:
        side, y = touchdown["side"], touchdown["y_m"]
        previous = last.get(side)
        other = last.get("left" if side == "right" else "right")
        last[side] = touchdown
        if previous is None:
            continue
        before_contact = contact_time_s is None or touchdown["time_s"] < contact_time_s
        if side == wall_side and before_contact and y - previous["y_m"] >= threshold:
            steps += 1
        if touchdown["time_s"] < push_start_s or other is None:
            continue
        width = abs(y - other["y_m"])
        footsteps.append({
            "time_s": touchdown["time_s"], "foot": "wall" if side == wall_side else "far",
            "x_m": touchdown["x_m"], "y_m": y, "width_m": width,
            "at_max_width": bool(width >= gait.max_step_width_m - tol),
            "at_min_width": bool(width <= gait.min_step_width_m + tol),
            "at_wall_limit": bool(side == wall_side and y >= limit - tol),
        })
    return {"steps_toward_wall": steps, "footsteps": footsteps}


# --------------------------------------------------------------------------- bisection


def bisect_max_force(
    survives: Callable[[float], bool],
    lo: float,
    hi: float,
    tol: float,
    max_iter: int = 60,
    *,
    check_lo: bool = True,
) -> tuple[float, list[dict]]:
    """The largest push force the robot survives, by bisection at a fixed push duration.

    Assumption (monotonicity): there is a threshold ``f*`` with ``survives(f)``
    True for every ``f <= f*`` and False above: a harder push never makes
    recovery easier. Under it the answer is within ``tol`` below ``f*``.
    Without it (a non-monotone ``survives``) the result is still a genuine
    transition: ``survives(value)`` was True and ``survives(b)`` False for the
    bracket end ``b`` with ``b - value <= tol`` (unless ``max_iter`` ran out),
    but not necessarily the largest one.

    Args:
        survives: runs one push of the given force (newtons) and says whether
            the robot recovered.
        lo: a force in newtons that is survived (``check_lo`` tests it).
        hi: the search ceiling in newtons, > lo.
        tol: the bracket width in newtons at which to stop, > 0.
        max_iter: the most bisection steps (evaluations between lo and hi).
        check_lo: evaluate ``survives(lo)``; pass False when ``lo`` is known to
            be survived (e.g. no push at all) to save one simulation.

    Returns:
        (value, history): ``value`` is the largest force in newtons known to be
        survived, which is ``hi`` itself when ``hi`` is survived (then the true
        maximum is censored at ``hi``: no False in the history). ``history``
        lists every evaluation in order as ``{"force_n", "survived"}``.

    Raises:
        ConfigError: invalid bounds or tolerances.
        SweepError: ``survives(lo)`` is False: the maximum is below the range.
    """
    lo = require_finite_scalar("lo", lo)
    hi = require_finite_scalar("hi", hi)
    tol = require_positive("tol", tol)
    max_iter = require_positive_int("max_iter", max_iter)
    if not hi > lo:
        raise ConfigError(f"hi={hi!r} must be > lo={lo!r}")
    history: list[dict] = []

    def evaluate(force: float) -> bool:
        survived = bool(survives(force))
        history.append({"force_n": float(force), "survived": survived})
        return survived

    if check_lo and not evaluate(lo):
        raise SweepError(f"survives(lo={lo!r}) is False: the maximum force is below the range")
    if evaluate(hi):
        return hi, history
    for _ in range(max_iter):
        if hi - lo <= tol:
            break
        middle = 0.5 * (lo + hi)
        if evaluate(middle):
            lo = middle
        else:
            hi = middle
    return lo, history


def bisection_steps(lo: float, hi: float, tol: float) -> int:
    """Bisection steps after which the bracket [lo, hi] is at most ``tol`` wide."""
    width = require_finite_scalar("hi - lo", hi - lo)
    return max(0, math.ceil(math.log2(width / require_positive("tol", tol))))
