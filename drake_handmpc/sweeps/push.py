"""The push-recovery case: the maximum recoverable impulse of one sweep cell.

Used by ``push-sweep`` (the paper's Fig. 4) and ``push-map`` (direction x
gait phase x wall distance). One module of about 680 lines on purpose: the
case's geometry, its one push, and the bisection over pushes read each other's
definitions, and splitting them would only scatter one measurement.

One cell is a :class:`PushRecoveryCase`, a frozen dataclass of plain values (it
pickles and goes through :func:`~drake_handmpc.sweeps.cases.make_case`); the
sweep worker :func:`max_impulse_worker` builds its own Diagram from it, so it
runs the same serially, in a process pool or on a Ray node.

The measurement
    At a fixed push duration ``T`` (0.1 s by default) the largest survived push
    force ``F*`` is found by bisection (:func:`bisect_max_force`) on
    ``[force_min_n, force_max_n]`` down to ``force_tol_n``; the maximum
    recoverable impulse is ``F* T`` (both are in the output). ``survives(F)``
    runs the whole closed loop once with a push of ``F`` newtons and reads the
    plant's one fall flag:

    - ``plant="lipm"``: the reduced closed loop of
      :func:`~drake_handmpc.reduced_loop.run_lipm_push` (Stage-1 MPC,
      LIPM plant, hand planner and reduced hand next to the wall); the fall is
      its ``summary["fell"]``, the LipmPlant's latched capture-point criterion.
    - ``plant="humanoid"``: ``drake_handmpc.closed_loop.run_closed_loop`` (the
      full humanoid Diagram) on the shipped ``default`` demo scenario with
      the case's wall, push, hand switch and seed (:func:`case_scenario`);
      the fall is its ``summary["fell"]``, the definition of
      :mod:`drake_handmpc.falls`.

    A second bracket over the same runs counts a push as recovered only within
    the contact's limits (no fall, the hand's true normal force within its
    candidate's limit, little slip: :mod:`drake_handmpc.sweeps.push_limits`);
    the tables' gains use it. Each bracket keeps its smallest failing run,
    classified by what failed first.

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

Seeds
    Every case carries ``seed``. The reduced closed loop is deterministic and
    draws no random numbers, so for ``lipm`` the seed only labels the case; the
    humanoid closed loop receives it (sensor noise).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from drake_handmpc.config import GaitConfig, PushConfig
from drake_handmpc.environment.surface import FOOT_CLEARANCE_M
from drake_handmpc.errors import ConfigError
from drake_handmpc.sweeps import push_limits
from drake_handmpc.sweeps.cases import SweepError
from drake_handmpc.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_nonnegative_int,
    require_positive,
    require_positive_int,
)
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
    from drake_handmpc.scenario import load_scenario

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


# --------------------------------------------------------------------------- the case


@dataclasses.dataclass(frozen=True)
class PushRecoveryCase:
    """One cell of a push-recovery sweep (plain values only: it pickles and hashes).

    Attributes:
        plant: ``"lipm"`` or ``"humanoid"``.
        recovery_steps: the wall-distance label, recovery steps allowed before hand contact.
        wall_y_m: the wall face y, m (from the label by :func:`wall_y_for_recovery_steps`).
        foot_clearance_m: footstep distance kept from the wall face, m.
        gait_phase: fraction of the stride at push onset, in [0, 1).
        push_start_s: push onset, s (from the phase by :func:`push_start_for_phase`).
        push_direction_xy: unit push direction in world (x, y); (0, 1) is toward the wall.
        push_duration_s: the fixed push duration T, s.
        hand_enabled: whether the hand planner may make a contact.
        seed: random seed of the run (see the module docstring).
        settle_s: simulated time after the push ends within which a fall counts, s.
        force_min_n: lower end of the bisection, N (checked to be survived).
        force_max_n: search ceiling, N (a survived ceiling is reported as censored).
        force_tol_n: bisection bracket width at which to stop, N.
        mu: friction coefficient of every wall candidate.
        stage1: YAML mapping with ``mpc`` and/or ``contact_planner`` fields set on
            both plants (e.g. ``{mpc: {terminal: none}, contact_planner: {trigger:
            dcm}}``); ``"{}"`` keeps the defaults.
        wall_side: the plant's wall-side foot, "left" or "right" (:func:`plant_wall_side`);
            the gait phase counts from its first lift-off.
        stage1_polygon: one of ``STAGE1_POLYGONS``: ``"real"`` replaces the
            ``mpc.support_polygon_scale`` by ``REAL_POLYGON_SCALE`` (the strongest
            stepping-only baseline).
        monotonic_grid_points: forces of the coarse grid below the bracket that are run
            to check that survival is monotonic in the force (0: no check).
    """

    plant: str = "lipm"
    recovery_steps: int = 1
    wall_y_m: float = 0.7
    foot_clearance_m: float = FOOT_CLEARANCE_M
    gait_phase: float = 0.5
    push_start_s: float = 2.1
    push_direction_xy: tuple[float, float] = TOWARD_WALL_XY
    push_duration_s: float = 0.1
    hand_enabled: bool = True
    seed: int = 0
    settle_s: float = 3.0
    force_min_n: float = 0.0
    force_max_n: float = 800.0
    force_tol_n: float = 5.0
    mu: float = 1.0
    stage1: str = "{}"
    wall_side: str = "left"
    stage1_polygon: str = "conservative"
    monotonic_grid_points: int = MONOTONIC_GRID_POINTS

    @property
    def duration_s(self) -> float:
        """Simulated time of one run: push onset + push + settle, s."""
        return self.push_start_s + self.push_duration_s + self.settle_s

    def validate(self) -> PushRecoveryCase:
        """Raises ConfigError naming the first invalid field; returns self."""
        if self.plant not in PLANTS:
            raise ConfigError(f"case.plant={self.plant!r} must be one of {PLANTS}")
        require_nonnegative_int("case.recovery_steps", self.recovery_steps)
        require_finite_scalar("case.wall_y_m", self.wall_y_m)
        require_nonnegative("case.foot_clearance_m", self.foot_clearance_m)
        phase = require_finite_scalar("case.gait_phase", self.gait_phase)
        if not 0.0 <= phase < 1.0:
            raise ConfigError(f"case.gait_phase={self.gait_phase!r} must be in [0, 1)")
        require_nonnegative("case.push_start_s", self.push_start_s)
        direction = require_finite_array("case.push_direction_xy", self.push_direction_xy, (2,))
        if abs(float(np.linalg.norm(direction)) - 1.0) > 1e-9:
            raise ConfigError(
                f"case.push_direction_xy={self.push_direction_xy!r} must be a unit vector"
            )
        require_positive("case.push_duration_s", self.push_duration_s)
        if not isinstance(self.hand_enabled, bool):
            raise ConfigError(f"case.hand_enabled={self.hand_enabled!r} must be a bool")
        require_nonnegative_int("case.seed", self.seed)
        require_positive("case.settle_s", self.settle_s)
        lo = require_nonnegative("case.force_min_n", self.force_min_n)
        hi = require_positive("case.force_max_n", self.force_max_n)
        if not hi > lo:
            raise ConfigError(
                f"case.force_max_n={self.force_max_n!r} must be > case.force_min_n={lo!r}"
            )
        require_positive("case.force_tol_n", self.force_tol_n)
        require_positive("case.mu", self.mu)
        check_stage1(self.stage1)
        if self.wall_side not in ("left", "right"):
            raise ConfigError(f"case.wall_side={self.wall_side!r} must be 'left' or 'right'")
        if self.stage1_polygon not in STAGE1_POLYGONS:
            raise ConfigError(f"case.stage1_polygon={self.stage1_polygon!r} must be one of "
                              f"{STAGE1_POLYGONS}")
        require_nonnegative_int("case.monotonic_grid_points", self.monotonic_grid_points)
        return self

    def stage1_text(self) -> str:
        """The case's ``stage1`` YAML with ``stage1_polygon`` applied (what the runs get)."""
        import yaml

        if self.stage1_polygon == "conservative":
            return self.stage1
        import dataclasses

        from drake_handmpc.walking.planner import stage1_config_class

        data = yaml.safe_load(self.stage1) or {}
        stage1 = data.setdefault("mpc", {})
        kind = stage1_config_class(stage1.get("kind", "lipm_mpc"), "case.stage1: mpc.kind")
        if "support_polygon_scale" not in {f.name for f in dataclasses.fields(kind)}:
            return self.stage1  # a kind that plans in the real foot already
        stage1["support_polygon_scale"] = REAL_POLYGON_SCALE
        return yaml.safe_dump(data, default_flow_style=True).strip()

    @classmethod
    def from_params(cls, params) -> PushRecoveryCase:
        """The case from its dict (what a sweep worker receives); validated.

        Raises:
            ConfigError: an unknown or invalid field.
        """
        if isinstance(params, cls):
            return params.validate()
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise ConfigError(f"case fields {unknown} are unknown; known: {sorted(known)}")
        values = dict(params)
        if "push_direction_xy" in values:
            values["push_direction_xy"] = tuple(float(v) for v in values["push_direction_xy"])
        return cls(**values).validate()


def check_stage1(text: str) -> None:
    """Checks a case's ``stage1`` YAML: a mapping with ``mpc`` (a Stage-1 entry, kind-tagged
    or fields of the scenario's kind, see ``walking.planner``) and/or ``contact_planner``
    fields, merged on the scenario of each plant (:func:`case_scenario`).

    Raises:
        ConfigError: not such a mapping, or a field or value the scenario refuses (named).
    """
    import yaml

    from drake_handmpc.scenario import load_scenario
    from drake_handmpc.yaml_check import compose_yaml

    try:
        if isinstance(text, str):  # bounded first: depth, expansion, duplicate keys, tags
            compose_yaml(text, "case.stage1")
        data = yaml.safe_load(text) if isinstance(text, str) else None
    except yaml.YAMLError as error:
        raise ConfigError(f"case.stage1={text!r} is not YAML: {error}") from None
    if not isinstance(data, dict) or not set(data) <= {"mpc", "contact_planner"} or not all(
            isinstance(v, dict) for v in data.values()):
        raise ConfigError(f"case.stage1={text!r} must be a mapping with 'mpc' and/or "
                          "'contact_planner' mappings")
    for plant, name in CASE_SCENARIOS.items():
        try:
            load_scenario(None, name, scenario_text=text)
        except ConfigError as error:
            raise ConfigError(f"case.stage1={text!r} ({plant}): {error}") from None


def direction_from_angle(angle_deg: float) -> tuple[float, float]:
    """Unit (x, y) of a push direction given by its angle from +x toward +y, degrees.

    90 degrees is toward the wall. Components are rounded to 12 digits so that
    the same angle gives bit-identical case content (and case id) everywhere.
    """
    angle = math.radians(require_finite_scalar("angle_deg", angle_deg))
    x, y = round(math.cos(angle), 12), round(math.sin(angle), 12)
    norm = math.hypot(x, y)
    return (x / norm + 0.0, y / norm + 0.0)  # + 0.0 turns -0.0 into 0.0


def make_push_case(*, plant: str = "lipm", recovery_steps: int = 1, gait_phase: float = 0.5,
                   push_direction_xy: Sequence[float] = TOWARD_WALL_XY,
                   push_duration_s: float = 0.1, hand_enabled: bool = True, seed: int = 0,
                   settle_s: float | None = None, force_min_n: float = 0.0,
                   force_max_n: float = 800.0, force_tol_n: float = 5.0, mu: float = 1.0,
                   foot_clearance_m: float = FOOT_CLEARANCE_M,
                   gait: GaitConfig | None = None, stage1: str = "{}",
                   stage1_polygon: str = "conservative",
                   monotonic_grid_points: int = MONOTONIC_GRID_POINTS) -> PushRecoveryCase:
    """A validated case with the wall distance and push onset derived from their labels.

    Args:
        plant: ``"lipm"`` or ``"humanoid"``.
        recovery_steps: wall-distance label (recovery steps before hand contact).
        gait_phase: fraction of the stride at push onset, in [0, 1).
        push_direction_xy: push direction (x, y) in world, normalized here.
        push_duration_s: fixed push duration, s.
        hand_enabled: whether the hand may make a contact.
        seed: the run's random seed.
        settle_s: time after the push within which a fall counts, s; None: the
            protocol's (:func:`protocol_settle_s`).
        force_min_n, force_max_n, force_tol_n: bisection range and tolerance, N.
        mu: wall friction coefficient.
        foot_clearance_m: footstep distance kept from the wall, m.
        gait: the gait (default GaitConfig(), what the closed loops run).
        stage1: ``mpc`` / ``contact_planner`` fields for both plants, YAML text.
        stage1_polygon: "conservative" or "real" (see :class:`PushRecoveryCase`).
        monotonic_grid_points: the coarse grid's size below the bracket.
    """
    direction = require_finite_array("push_direction_xy", push_direction_xy, (2,))
    norm = float(np.linalg.norm(direction))
    if norm < 1e-9:
        raise ConfigError(f"push_direction_xy={push_direction_xy!r} must be non-zero")
    direction = tuple(float(v) for v in direction / norm)
    wall_y = wall_y_for_recovery_steps(recovery_steps, gait, foot_clearance_m)
    wall_side = plant_wall_side(plant)
    start = round(push_start_for_phase(gait_phase, wall_side, gait), 12)
    if settle_s is None:
        settle_s = round(protocol_settle_s(start, push_duration_s, wall_side, gait), 12)
    return PushRecoveryCase(
        plant=plant, recovery_steps=int(recovery_steps), wall_y_m=round(wall_y, 12),
        foot_clearance_m=float(foot_clearance_m), gait_phase=float(gait_phase),
        push_start_s=start,
        push_direction_xy=direction, push_duration_s=float(push_duration_s),
        hand_enabled=bool(hand_enabled), seed=int(seed), settle_s=float(settle_s),
        force_min_n=float(force_min_n), force_max_n=float(force_max_n),
        force_tol_n=float(force_tol_n), mu=float(mu), stage1=str(stage1),
        wall_side=wall_side, stage1_polygon=str(stage1_polygon),
        monotonic_grid_points=int(monotonic_grid_points),
    ).validate()


# --------------------------------------------------------------------------- one push


def simulate_push(case: PushRecoveryCase, force_n: float) -> dict:
    """Runs the case's closed loop once with a push of ``force_n`` newtons.

    Returns:
        ``{"fell": bool, "force_n", "impulse_ns", "steps_toward_wall", "footsteps",
        "contact_time_s", "chosen_contact", "max_hand_force_n", "fall_time_s",
        "sim_time_s"}``: a fallen run stops ``falls.FALL_STOP_MARGIN_S`` after its
        fall (``sim_time_s`` says where it ended, ``fall_time_s`` when it fell);
        ``steps_toward_wall`` counts the recovery steps toward the wall before the
        hand's first contact (over the whole run when there was none) and
        ``footsteps`` lists every touchdown from the push on with its width and
        whether it is at a step limit (:func:`stepping_record`); the last four may
        be None when the plant does not report them.
        Also ``within_limits`` (the recovery rule of
        :func:`~drake_handmpc.sweeps.push_limits.recovery_verdict`), ``violations``,
        ``limit_reason`` and ``limit_events`` (:func:`~drake_handmpc.sweeps.push_limits.
        classify_limit`) and ``signals``, the recorded signals they are computed from.

    Raises:
        ConfigError: an invalid case or force.
    """
    case = case.validate()
    force = require_nonnegative("force_n", force_n)
    push = PushConfig(force_n=force, start_s=case.push_start_s, duration_s=case.push_duration_s,
                      direction=list(case.push_direction_xy)).validate("push")
    stepping = {"wall_side": case.wall_side, "wall_y_m": case.wall_y_m,
                "foot_clearance_m": case.foot_clearance_m, "push_start_s": case.push_start_s}
    scenario = case_scenario(case, force)
    if scenario.plant == "lipm":
        from drake_handmpc.reduced_loop import run_lipm_push

        result = run_lipm_push(scenario)
        summary, log = result["summary"], result["log"]
        touchdowns = touchdowns_from_foot_state(log["times_s"], log["foot_state"])
        signals = push_limits.lipm_run_signals(result, scenario.contact_candidates(), push)
    else:
        from drake_handmpc.closed_loop import run_closed_loop
        from drake_handmpc.environment import only_surface

        result = run_closed_loop(scenario)
        summary, log = result["summary"], result["log"]
        signals = push_limits.humanoid_run_signals(scenario, log)
        normal = only_surface(scenario.surfaces, "wall").rotation_WA()[:2, 0]
        touchdowns = touchdowns_from_soles(log.times_s, log.sole_positions, -normal)
    contact_time = summary.get("contact_time_s")
    contact_time = None if contact_time is None or contact_time < 0.0 else contact_time
    record = stepping_record(touchdowns, contact_time_s=contact_time, **stepping)
    return {
        "fell": bool(summary["fell"]),
        "force_n": force,
        "impulse_ns": force * case.push_duration_s,
        **record,
        "contact_time_s": contact_time,
        "chosen_contact": summary.get("chosen_contact") or None,
        "max_hand_force_n": summary.get("max_hand_force_n"),
        "fall_time_s": summary.get("fall_time_s"),
        "sim_time_s": summary.get("sim_time_s"),
        **_judged(signals),
    }


def _judged(signals: dict) -> dict:
    """A run's recovery verdict and limit reason (``sweeps.push_limits``), with its signals."""
    verdict = push_limits.recovery_verdict(signals)
    limit = push_limits.classify_limit(signals)
    return {"within_limits": verdict["within_limits"], "violations": verdict["violations"],
            "limit_reason": limit["reason"], "limit_events": limit["events"],
            "signals": signals}


CASE_SCENARIOS = {"humanoid": "default", "lipm": "lipm_push"}
"""The shipped scenario each plant's cases start from (both: a wall, a hand, a push)."""


def case_scenario(case: PushRecoveryCase, force_n: float):
    """The closed-loop Scenario of a case on its plant: the shipped scenario of
    ``CASE_SCENARIOS`` (the humanoid's demo, the reduced model's ``lipm_push``) with the
    case's Stage-1 fields, wall distance and clearance, push, hand switch, friction and
    seed.

    The case is written in the frame of the reduced model, wall on the robot's left
    (+y); a scenario's wall may face the robot from either side, so the case's
    lateral axis is mapped onto the wall's inward direction ``-n`` (``n`` the wall's
    outward normal): the push direction ``(d_x, d_y)`` becomes ``d_x x + d_y (-n)`` and
    the wall surface is moved along ``n`` to lie ``wall_y_m`` from the origin
    (:func:`~drake_handmpc.environment.place_wall`; the along-wall position is kept). The
    gait phase counts from the first lift-off of the wall-side foot on both plants
    (``case.push_start_s``): with the shipped demo (wall on the right, left stance first)
    that is the first lift-off, at 1.0 s.

    Raises:
        ConfigError: the scenario's gait maps ``wall_y_m`` to another recovery-step
            label than the case's, or (humanoid) the run would be shorter than the fall
            window.
    """
    from drake_handmpc.environment import only_surface, place_wall
    from drake_handmpc.falls import MIN_JUDGED_AFTER_PUSH_S
    from drake_handmpc.scenario import load_scenario

    text = case.stage1_text()
    scenario = load_scenario(scenario_name=CASE_SCENARIOS[case.plant], scenario_text=text)
    steps = recovery_steps_allowed(case.wall_y_m, scenario.gait, case.foot_clearance_m)
    if steps != case.recovery_steps:
        raise ConfigError(
            f"case.wall_y_m={case.wall_y_m!r} allows {steps} recovery step(s) with the "
            f"{case.plant} scenario's gait, not case.recovery_steps={case.recovery_steps!r}")
    if case.plant == "humanoid" and case.settle_s < MIN_JUDGED_AFTER_PUSH_S:
        raise ConfigError(f"case.settle_s={case.settle_s!r} must be >= "
                          f"{MIN_JUDGED_AFTER_PUSH_S} s for the humanoid's fall verdict")
    wall = place_wall(only_surface(scenario.surfaces, "wall"), case.wall_y_m)
    normal = np.round(wall.rotation_WA()[:2, 0], 12) + 0.0  # no 1e-17 noise in the case's log
    wall.foot_clearance_m = float(case.foot_clearance_m)
    wall.friction_mu = float(case.mu)
    for candidate in wall.candidates:
        candidate.mu = float(case.mu)
    dx, dy = case.push_direction_xy
    direction = np.array([1.0, 0.0]) * dx - normal * dy
    scenario.push = PushConfig(force_n=float(force_n), start_s=case.push_start_s,
                               duration_s=case.push_duration_s,
                               direction=[float(v) for v in direction])
    scenario.hand_enabled = bool(case.hand_enabled)
    scenario.simulation.random_seed = int(case.seed)
    scenario.simulation.duration_s = float(case.duration_s)
    return scenario.validate()


def find_max_impulse(case: PushRecoveryCase) -> dict:
    """The largest survived push force and impulse of a case, by bisection on the force,
    in two brackets: survived at all, and recovered within the contact's limits, each
    checked for monotonic survival on a coarse grid below it.

    Both brackets bisect ``[force_min_n, force_max_n]`` down to ``force_tol_n``; the
    second with the rule of :func:`drake_handmpc.sweeps.push_limits.recovery_verdict`
    (no fall, the hand's true normal force within its candidate's limit, slip on at most
    ``MAX_SLIP_FRACTION`` of the contact samples). They share their runs (a force is
    simulated once), so without the hand, where the rules agree, the second costs little.
    After each bisection (:func:`bisect_max_force`) the pushes of
    ``case.monotonic_grid_points`` forces evenly spaced in (``force_min_n``, F*) are run
    too. If one of them fails, the outcome is not monotonic in the force: the bracket is
    moved to [the largest passing force below the lowest failing one, that failing
    force] and bisected again there, so F* is then the largest force passed below every
    failing push seen (``non_monotonic`` True).

    Returns:
        A JSON-ready dict. The survived bracket at the top level: ``max_force_n`` (F*,
        N), ``push_duration_s`` (T, s), ``max_impulse_ns`` (F* T, N s),
        ``first_fall_force_n`` (the smallest force seen to fall, N; None when
        censored), ``censored`` (the ceiling ``force_max_n`` was survived and no grid
        push fell: the true maximum is above it), ``non_monotonic``, ``grid`` (the
        grid's forces and outcomes), ``history`` (every evaluated force and outcome, in
        order), ``at_max`` (the run at F*: steps toward the wall, footsteps, contact
        time, chosen contact, peak hand force, its verdict and signals), ``at_failure``
        (the run at the smallest failing force, None when censored) and
        ``limit_reason`` (what failed first in it, ``push_limits.classify_limit``;
        "none" when censored). ``within_limits``: the same keys for the second bracket
        (``first_failure_force_n`` for the smallest force that did not recover within
        limits). ``stage1_polygon``, ``n_simulations`` (distinct runs of both),
        ``simulated_s`` (their simulated time, s: each fallen run stops at its fall plus
        ``falls.FALL_STOP_MARGIN_S``).

    Raises:
        SweepError: the lower end ``force_min_n`` already falls.
    """
    case = case.validate()
    runs: dict[float, dict] = {}

    def run(force: float) -> dict:
        force = float(force)
        if force not in runs:
            runs[force] = simulate_push(case, force)
        return runs[force]

    def survived(outcome: dict) -> bool:
        return not outcome["fell"]

    def within(outcome: dict) -> bool:
        return bool(outcome["within_limits"])

    survived_bracket = _bracket(case, run, runs, survived)
    within_bracket = _bracket(case, run, runs, within)
    within_bracket["first_failure_force_n"] = within_bracket.pop("first_fall_force_n")
    return {
        "plant": case.plant,
        "recovery_steps": case.recovery_steps,
        "hand_enabled": case.hand_enabled,
        "stage1_polygon": case.stage1_polygon,
        **survived_bracket,
        "force_tol_n": float(case.force_tol_n),
        "n_simulations": len(runs),
        "simulated_s": float(sum(run["sim_time_s"] for run in runs.values()
                                 if run.get("sim_time_s") is not None)),
        "within_limits": within_bracket,
    }


def _bracket(case: PushRecoveryCase, run, runs: dict[float, dict], passes) -> dict:
    """One bracket of :func:`find_max_impulse`: the bisection of ``passes(run(force))``,
    its monotonicity grid and, where the grid fails, the bisection below the lowest
    failing push, from the runs shared with the other bracket."""
    value, history = bisect_max_force(lambda force: passes(run(force)), case.force_min_n,
                                      case.force_max_n, case.force_tol_n)
    n = case.monotonic_grid_points
    # Strictly between force_min_n (passed) and F*: none when F* is force_min_n.
    grid_forces = [case.force_min_n + (value - case.force_min_n) * (i + 1) / (n + 1)
                   for i in range(n)] if value > case.force_min_n else []
    grid = []
    for force in grid_forces:
        seen = any(entry["force_n"] == float(force) for entry in history)
        ok = passes(run(force))
        if not seen:
            history.append({"force_n": float(force), "survived": ok})
        grid.append({"force_n": float(force), "survived": ok})
    failing = sorted(f for f, outcome in runs.items() if not passes(outcome))
    non_monotonic = bool(failing) and failing[0] < value
    if non_monotonic:
        lowest = failing[0]
        below = max(f for f, outcome in runs.items() if passes(outcome) and f < lowest)
        refined, more = bisect_max_force(lambda force: passes(run(force)), below, lowest,
                                         case.force_tol_n, check_lo=False)
        history.extend(entry for entry in more if entry["force_n"] not in (below, lowest))
        value = refined
        failing = sorted(f for f, outcome in runs.items() if not passes(outcome))
    at_max = dict(runs[float(value)])
    at_max.pop("fell")
    at_failure = dict(runs[failing[0]]) if failing else None
    return {
        "max_force_n": float(value),
        "push_duration_s": float(case.push_duration_s),
        "max_impulse_ns": float(value) * case.push_duration_s,
        "first_fall_force_n": failing[0] if failing else None,
        "censored": not failing,
        "non_monotonic": non_monotonic,
        "grid": grid,
        "history": history,
        "at_max": at_max,
        "at_failure": at_failure,
        "limit_reason": at_failure["limit_reason"] if at_failure else "none",
    }


def max_impulse_worker(case: dict) -> dict:
    """Sweep worker: a :class:`PushRecoveryCase` as a dict -> :func:`find_max_impulse`'s dict."""
    return find_max_impulse(PushRecoveryCase.from_params(case))


def settings_fingerprint(case: PushRecoveryCase) -> dict:
    """What every case shares and the grid does not say: recorded in the sweep manifest."""
    from drake_handmpc.config import MpcConfig, RobotConfig

    return {
        "gait": dataclasses.asdict(GaitConfig()),
        "robot": dataclasses.asdict(RobotConfig()),
        "mpc": dataclasses.asdict(MpcConfig()),
        "plant": case.plant,
    }




WORKER = "drake_handmpc.sweeps.push:max_impulse_worker"
"""The sweep-runner worker every push experiment uses."""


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
