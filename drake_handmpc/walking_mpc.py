"""Stage-1 walking MPC (paper Sec. IV-A, after Herdt et al. 2010): CoM, footsteps, ZMP slack.

Problem -> QP -> plan. Per axis the decision variables are the CoM jerk over the
horizon (N), the positions of the footsteps that touch down inside the horizon,
and the ZMP slack S_k (N). The ZMP constraint is written as the paper writes it::

    Z_lo - S_k <= Z_lipm,k <= Z_hi - S_k        k = 1 .. N

with ``[Z_lo, Z_hi]`` the conservative support box (the foot box scaled by
``mpc.support_polygon_scale`` about the foot centre). Comparing with paper
eq. 6, ``Z_lo - Delta Z <= Z_lipm <= Z_hi - Delta Z``, the ZMP shift a hand
force must produce is exactly **Delta Z = S** (not -S): the slack trajectory of
a plan is the Delta Z trajectory Stage 2 plans the hand force for. S_k = 0 for
the first N_D steps (``reach_delay_steps``).

Gait (fixed timing, integer MPC steps): cycle q starts at tick q C (C = double +
single support ticks) with footstep q touching down; double support lasts the
first ``double_support_ticks`` ticks of the cycle, then footstep q - 1 lifts off
and footstep q is the single-support stance foot until footstep q + 1 lands at
tick (q + 1) C. Footstep 0 is the initial ``gait.first_stance_side`` foot,
footstep -1 the other one; sides alternate.

Double support: at a ZMP sample in double support the ZMP is bounded by the
conservative box of the foot that is about to lift off (the previous stance
foot); the transfer to the new stance foot happens during the last
double-support interval, while both feet are on the ground. That region is a
subset of the convex hull of both feet, so it is conservative.

No-step half-planes: each :class:`NoStepHalfPlane` ``(n, d)`` requires every
planned footstep centre p (world xy) to satisfy ``n . p >= d``; n points from
the forbidden side into the allowed side. A wall whose face is the line
``n . p = w`` with feet kept 0.35 m away is ``NoStepHalfPlane(n, w + 0.35)``.

Coordinates: world frame W, z up; positions in m, velocities m/s, times s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SIDES = ("left", "right")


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

    @property
    def horizon_steps(self) -> int:
        """N, the number of samples."""
        return int(self.sample_times_s.shape[0])

    def com_state_at(self, time_s: float) -> np.ndarray:
        """(3, 3) CoM position, velocity, acceleration at ``time_s`` (rows; m, m/s, m/s^2).

        Integrates the piecewise-constant jerk exactly; before the start it
        returns the initial state, after the horizon it continues with zero jerk.
        """
        T = self.period_s
        elapsed = max(0.0, float(time_s) - self.start_time_s)
        state = self.initial_com_state.copy()
        x = state[:, :2].copy()  # rows p, v, a; columns x, y
        N = self.horizon_steps
        full = min(int(np.floor(elapsed / T + 1e-9)), N)
        if full > 0:
            x = np.stack(
                [self.com_position[full - 1, :2], self.com_velocity[full - 1, :2],
                 self.com_acceleration[full - 1, :2]]
            )
        tau = elapsed - full * T
        jerk = self.com_jerk_xy[full] if full < N else np.zeros(2)
        p, v, a = x
        out = np.stack(
            [
                p + v * tau + a * tau**2 / 2.0 + jerk * tau**3 / 6.0,
                v + a * tau + jerk * tau**2 / 2.0,
                a + jerk * tau,
            ]
        )
        state[:, :2] = out
        return state
