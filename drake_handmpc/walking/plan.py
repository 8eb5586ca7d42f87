"""Plan types of the walking package: what a Stage-1 planner hands downstream.

:class:`WalkingPlan` (one solve over the horizon: CoM, ZMP, slack, footsteps),
:class:`FootstepPlan` (the foot-level view at one time, the ``footstep_plan``
port), :class:`Footstep`, :class:`Footholds` (where the feet are),
:class:`NoStepHalfPlane` (a region footsteps stay out of) and
:class:`ComSegments` (a plan's CoM trajectory as scalar knots, for 1 kHz readers).

Every type is a frozen value: no cache hides on it. World frame W, z up;
positions in m, velocities m/s, times s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.core.validation import require_finite_array, require_finite_scalar


@dataclass(frozen=True)
class Footstep:
    """One planned (or landed) footstep.

    Attributes:
        position_xy: (2,) foot centre in world, metres (feet keep zero yaw).
        side: ``"left"`` or ``"right"``.
        liftoff_time_s: when this foot leaves its previous foothold, seconds.
        touchdown_time_s: when it lands at ``position_xy``, seconds.
    """

    position_xy: np.ndarray
    side: str
    liftoff_time_s: float
    touchdown_time_s: float


@dataclass(frozen=True)
class NoStepHalfPlane:
    """Footstep centres p (world xy, m) must satisfy ``normal_xy . p >= offset_m``.

    Attributes:
        normal_xy: (2,) unit normal pointing into the allowed side (normalized
            by the MPC at construction).
        offset_m: offset d in metres.
    """

    normal_xy: tuple[float, float]
    offset_m: float


@dataclass(frozen=True)
class FootstepPlan:
    """What a foot-level consumer needs at the current time (the ``footstep_plan`` port).

    Attributes:
        time_s: the time this was evaluated for, seconds.
        stance_side: side of the single-support stance foot of the current
            cycle (in double support: the foot that just landed).
        stance_position_xy: (2,) that foot's centre, metres.
        swing_side: the other side.
        swing_start_xy: (2,) where the other foot is now (its foothold before
            liftoff; during single support the foothold it lifted off from).
        in_double_support: both feet on the ground at ``time_s``.
        next_footstep: the next footstep the swing foot will land on, or None
            if the plan holds none.
        liftoff_time_s: liftoff of the swing foot of the current cycle, seconds.
        touchdown_time_s: its touchdown, seconds.
        gait_phase: fraction of the current gait cycle (double + single
            support) elapsed, in [0, 1).
    """

    time_s: float
    stance_side: str
    stance_position_xy: np.ndarray
    swing_side: str
    swing_start_xy: np.ndarray
    in_double_support: bool
    next_footstep: Footstep | None
    liftoff_time_s: float
    touchdown_time_s: float
    gait_phase: float


SOFTENED_STATUS = "constraint softened"
"""The words a plan's status carries when it needed the softened retry (``walking.lipm_mpc``)."""


@dataclass(frozen=True)
class WalkingPlan:
    """One Stage-1 MPC solution (or a fallback), in world frame.

    Sample k = 0 .. N-1 of every (N, .) array is at ``sample_times_s[k] =
    start_time_s + (k + 1) * period_s``; the jerk ``com_jerk_xy[k]`` is held
    over ``[start_time_s + k T, start_time_s + (k + 1) T)``.

    Attributes:
        start_time_s: time of the state the plan starts from, seconds.
        period_s: MPC step T, seconds.
        sample_times_s: (N,) sample times, seconds.
        initial_com_state: (3, 3) rows position, velocity, acceleration of the
            CoM at ``start_time_s`` (m, m/s, m/s^2; z row entries: height, 0, 0).
        com_jerk_xy: (N, 2) CoM jerk, m/s^3.
        com_position: (N, 3) CoM position incl. the constant height, m.
        com_velocity: (N, 3) m/s (z = 0).
        com_acceleration: (N, 3) m/s^2 (z = 0).
        zmp: (N, 2) LIPM ZMP ``c - h cdd / g`` (paper eq. 4), m.
        slack: (N, 2) S_k, m. The desired hand ZMP shift is Delta Z = S.
        zmp_lower: (N, 2) lower corner of the conservative box at each sample, m.
        zmp_upper: (N, 2) upper corner, m. Feasible: lower <= zmp + slack <= upper.
        support_center_xy: (N, 2) centre of the foot bounding each sample, m.
        footsteps: the planned footsteps inside the horizon, in order.
        stance_side: current stance side (see :class:`FootstepPlan`).
        stance_position_xy: (2,) current stance foot centre, m.
        other_foot_position_xy: (2,) the other foot's current foothold, m.
        in_double_support: both feet down at ``start_time_s``.
        gait_phase: fraction of the gait cycle elapsed at ``start_time_s``, [0, 1).
        reach_delay_steps: N_D used: S_k = 0 for the first N_D samples.
        status: solver status text (``"solved"``, or why it fell back).
        solve_time_s: wall time of the solve, seconds (0 for a fallback).
        failed: True when this plan is the previous one shifted (or the
            standing plan) because the solve failed.
        terminal_capture_point_xy: (2,) xi_N = c_N + v_N / omega at the horizon
            end, m (None for a fallback or with the terminal constraint off).
        virtual_footstep_xy: (2,) the virtual footstep V after the horizon that
            holds xi_N + S_N in its conservative box, m (None likewise).
        out_of_reach_polygon: the boxes are the foot scaled by
            ``mpc.out_of_reach_polygon_scale`` (the hand planner's out-of-reach latch set),
            not the conservative polygon.
    """

    start_time_s: float
    period_s: float
    sample_times_s: np.ndarray
    initial_com_state: np.ndarray
    com_jerk_xy: np.ndarray
    com_position: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    zmp: np.ndarray
    slack: np.ndarray
    zmp_lower: np.ndarray
    zmp_upper: np.ndarray
    support_center_xy: np.ndarray
    footsteps: tuple[Footstep, ...]
    stance_side: str
    stance_position_xy: np.ndarray
    other_foot_position_xy: np.ndarray
    in_double_support: bool
    gait_phase: float
    reach_delay_steps: int
    status: str
    solve_time_s: float
    failed: bool = field(default=False)
    terminal_capture_point_xy: np.ndarray | None = field(default=None)
    virtual_footstep_xy: np.ndarray | None = field(default=None)
    out_of_reach_polygon: bool = field(default=False)

    @property
    def softened(self) -> bool:
        """Whether this plan needed the softened retry (its terminal constraint softened)."""
        return SOFTENED_STATUS in self.status

    @property
    def horizon_steps(self) -> int:
        """N, the number of samples."""
        return int(self.sample_times_s.shape[0])

    def com_state_at(self, time_s: float) -> np.ndarray:
        """(3, 3) CoM position, velocity, acceleration at ``time_s`` (rows; m, m/s, m/s^2).

        Integrates the piecewise-constant jerk exactly; before the start it
        returns the initial state, after the horizon it continues with zero jerk.
        """
        return np.array(self.com_state_flat(time_s)).reshape(3, 3)

    def com_state_flat(self, time_s: float) -> list:
        """``com_state_at(time_s)`` flattened row by row: 9 floats ``[p; v; a]``.

        Builds the plan's :class:`ComSegments` on every call; a consumer that
        evaluates one plan at many times (the 1 kHz ``com_desired`` port) keeps
        ``ComSegments.of_plan(plan)`` itself (``WalkingMpcSystem`` holds it in a
        cache entry).
        """
        return ComSegments.of_plan(self).state_flat(time_s)


@dataclass(frozen=True)
class ComSegments:
    """A plan's CoM trajectory as scalar knots: the fast evaluator of ``com_state_flat``.

    Per jerk segment k = 0..N the xy position (m), velocity (m/s), acceleration
    (m/s^2) at its start and its jerk (m/s^3; zero after the horizon), as plain
    floats: the whole-body controller reads the CoM reference every 1 kHz tick,
    where numpy's per-call overhead on 2-vectors dominated.

    Attributes:
        start_time_s: the plan's start time, seconds.
        period_s: the MPC step T, seconds.
        knots: N + 1 tuples ``(px, py, vx, vy, ax, ay, jx, jy)``.
        z_column: ``(height, 0, 0)``: the constant z row of the CoM state (m, m/s, m/s^2).
    """

    start_time_s: float
    period_s: float
    knots: tuple
    z_column: tuple

    @staticmethod
    def of_plan(plan: WalkingPlan) -> ComSegments:
        """The knots of ``plan`` (ConfigError if its arrays disagree on N)."""
        N = plan.horizon_steps
        starts = np.vstack([
            plan.initial_com_state[:, :2].reshape(-1),
            np.hstack([plan.com_position[:, :2], plan.com_velocity[:, :2],
                       plan.com_acceleration[:, :2]]),
        ])  # (N + 1, 6): px py vx vy ax ay
        jerk = np.vstack([plan.com_jerk_xy, np.zeros((1, 2))])
        knots = tuple(tuple(row) for row in np.hstack([starts, jerk]).tolist())
        if len(knots) != N + 1:
            raise ConfigError(f"plan arrays hold {len(knots) - 1} samples, expected {N}")
        return ComSegments(start_time_s=plan.start_time_s, period_s=plan.period_s,
                           knots=knots, z_column=tuple(plan.initial_com_state[:, 2].tolist()))

    def state_flat(self, time_s: float) -> list:
        """9 floats ``[p; v; a]`` (m, m/s, m/s^2) at ``time_s`` (s): the piecewise-constant
        jerk integrated exactly; the initial state before the start, zero jerk after the
        horizon."""
        knots = self.knots
        T = self.period_s
        elapsed = max(0.0, float(time_s) - self.start_time_s)
        full = min(math.floor(elapsed / T + 1e-9), len(knots) - 1)
        px, py, vx, vy, ax, ay, jx, jy = knots[full]
        pz, vz, az = self.z_column
        tau = elapsed - full * T
        half_tau2, sixth_tau3 = tau * tau / 2.0, tau**3 / 6.0
        return [
            px + vx * tau + ax * half_tau2 + jx * sixth_tau3,
            py + vy * tau + ay * half_tau2 + jy * sixth_tau3,
            pz,
            vx + ax * tau + jx * half_tau2,
            vy + ay * tau + jy * half_tau2,
            vz,
            ax + jx * tau,
            ay + jy * tau,
            az,
        ]


@dataclass(frozen=True)
class Footholds:
    """Where each foot is on the ground (or last was), world xy in metres."""

    left_xy: np.ndarray
    right_xy: np.ndarray

    def of(self, side: str) -> np.ndarray:
        """(2,) foothold of ``side``."""
        return self.left_xy if side == "left" else self.right_xy

    def with_foot(self, side: str, position_xy) -> Footholds:
        """A copy with ``side`` moved to ``position_xy`` (m)."""
        position = np.asarray(position_xy, dtype=float).copy()
        if side == "left":
            return Footholds(left_xy=position, right_xy=self.right_xy.copy())
        return Footholds(left_xy=self.left_xy.copy(), right_xy=position)


def validated_half_plane(name: str, half_plane) -> tuple[np.ndarray, float]:
    """(unit normal (2,), offset m) of a :class:`NoStepHalfPlane`, scaled together.

    Raises ConfigError naming ``name`` for a wrong type, a non-finite or zero normal,
    or a non-finite offset.
    """
    if not isinstance(half_plane, NoStepHalfPlane):
        raise ConfigError(f"{name}={half_plane!r} must be a NoStepHalfPlane")
    normal = require_finite_array(f"{name}.normal_xy", half_plane.normal_xy, (2,))
    norm = float(np.linalg.norm(normal))
    if norm < 1e-9:
        raise ConfigError(f"{name}.normal_xy={half_plane.normal_xy!r} must be non-zero")
    offset = require_finite_scalar(f"{name}.offset_m", half_plane.offset_m)
    return normal / norm, offset / norm


def shifted_plan(plan: WalkingPlan, schedule, footholds: Footholds | None = None,
                 status: str = "shifted") -> WalkingPlan:
    """``plan`` one period later: first sample dropped, extended with zero jerk.

    The fallback of a failed solve, for any planner; the result is marked
    ``failed`` and carries ``status``. Footsteps that have landed by the new start
    are dropped; stance, phase and footholds follow ``schedule`` (a
    ``walking.gait.GaitSchedule``); ``footholds`` (m) default to the plan's own.
    """
    T = plan.period_s
    new_start = plan.start_time_s + T
    initial = plan.com_state_at(new_start)
    last = plan.com_state_at(plan.sample_times_s[-1] + T)

    def extend(array, tail):
        return np.vstack([array[1:], np.asarray(tail, dtype=float)[None, :]])

    last_zmp = last[0, :2] - plan.initial_com_state[0, 2] * last[2, :2] / GRAVITY
    gait = schedule.state(new_start)
    if footholds is None:
        footholds = Footholds(plan.stance_position_xy, plan.other_foot_position_xy)
        if plan.stance_side == "right":
            footholds = Footholds(plan.other_foot_position_xy, plan.stance_position_xy)
    stance = footholds.of(gait["stance_side"])
    other = footholds.of(gait["swing_side"])
    return WalkingPlan(
        start_time_s=new_start,
        period_s=T,
        sample_times_s=plan.sample_times_s + T,
        initial_com_state=initial,
        com_jerk_xy=np.vstack([plan.com_jerk_xy[1:], np.zeros((1, 2))]),
        com_position=extend(plan.com_position, last[0]),
        com_velocity=extend(plan.com_velocity, last[1]),
        com_acceleration=extend(plan.com_acceleration, last[2]),
        zmp=extend(plan.zmp, last_zmp),
        slack=extend(plan.slack, plan.slack[-1]),
        zmp_lower=extend(plan.zmp_lower, plan.zmp_lower[-1]),
        zmp_upper=extend(plan.zmp_upper, plan.zmp_upper[-1]),
        support_center_xy=extend(plan.support_center_xy, plan.support_center_xy[-1]),
        footsteps=tuple(step for step in plan.footsteps
                        if step.touchdown_time_s > new_start + 1e-9),
        stance_side=gait["stance_side"],
        stance_position_xy=np.array(stance, dtype=float),
        other_foot_position_xy=np.array(other, dtype=float),
        in_double_support=gait["in_double_support"],
        gait_phase=gait["gait_phase"],
        reach_delay_steps=plan.reach_delay_steps,
        status=status,
        solve_time_s=0.0,
        failed=True,
    )
