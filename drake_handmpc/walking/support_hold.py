"""A second Stage-1 planner: walk in place, the ZMP tracking the current support.

:class:`SupportHoldPlanner` keeps the feet where they are (every footstep lands
on the foothold it lifted off from) and plans the CoM jerk U over the horizon
by unconstrained least squares, per axis::

    min_U  0.5 (jerk_weight |U|^2 + zmp_weight |Z - Z_ref|^2 + velocity_weight |V|^2)

with Z = Pzs x0 + Pzu U the LIPM ZMP (``lipm.prediction_matrices``), V the CoM
velocity and Z_ref the centre of the support at each sample: the midpoint of
the feet before the first cycle, the foot about to lift off during a double
support, the stance foot during a single support (the same support sequence
the LIPM MPC bounds its ZMP with). The Hessian is fixed, so it is factored
once; a solve is two triangular solves per axis. There are no constraints, no
slack (the plan asks the hand for nothing) and the velocity command is ignored.

It exists to show the planner seam: this module plus one line in
``walking.planner._PLANNERS`` make ``mpc: SupportHoldConfig`` run through
``WalkingMpcSystem`` like the LIPM MPC does.
"""

from __future__ import annotations

import copy
import time
import typing
from dataclasses import dataclass

import numpy as np

from drake_handmpc.core.config import GaitConfig, RobotConfig
from drake_handmpc.core.lipm import prediction_matrices
from drake_handmpc.core.validation import require_positive, require_positive_int
from drake_handmpc.walking.gait import GaitSchedule, other_side
from drake_handmpc.walking.plan import (
    Footholds,
    Footstep,
    NoStepHalfPlane,
    WalkingPlan,
    validated_half_plane,
)
from drake_handmpc.walking.planner import (
    LipmPlannerBase,
    checked_initial_footholds,
    com_state_array,
)


@dataclass
class SupportHoldConfig:
    """Configuration of :class:`SupportHoldPlanner` (selects it in ``make_walking_planner``).

    Attributes:
        period_s: replanning period and jerk hold time T, seconds.
        horizon_steps: N, samples in the horizon.
        jerk_weight: weight on |U|^2, U in m/s^3.
        zmp_weight: weight on |Z - Z_ref|^2, m.
        velocity_weight: weight on |V|^2, m/s.
    """

    kind: typing.ClassVar[str] = "support_hold"
    # Its plans keep the ZMP in the real foot box (the Stage-1 protocol's scale).
    support_polygon_scale: typing.ClassVar[float] = 1.0

    period_s: float = 0.1
    horizon_steps: int = 16
    jerk_weight: float = 1e-4
    zmp_weight: float = 10.0
    velocity_weight: float = 1.0

    def summary_keys(self) -> dict:
        """Its keys in a run's summary: no terminal condition, no slack and no QP solver."""
        return {"stage1_terminal": None, "slack_bound_m": None, "solver": None}

    def validate(self, prefix: str = "mpc") -> SupportHoldConfig:
        """Raises ConfigError naming the field for a non-positive value; returns self."""
        require_positive(f"{prefix}.period_s", self.period_s)
        require_positive_int(f"{prefix}.horizon_steps", self.horizon_steps)
        for name in ("jerk_weight", "zmp_weight", "velocity_weight"):
            require_positive(f"{prefix}.{name}", getattr(self, name))
        return self


class SupportHoldPlanner(LipmPlannerBase):
    """Walks in place with the ZMP on the current support (a :class:`WalkingPlanner`).

    Args:
        robot: CoM height (m), foot size (m).
        gait: timing (s); the footsteps stay in place, so step limits are unused.
        config: a :class:`SupportHoldConfig`.
        no_step_half_planes: the initial feet must satisfy them (they never move).
        initial_footholds: feet at t = 0 (m); default ``(0, +-w/2)``.
        body_half_planes: CoM keep-out half-planes, checked (finite, non-zero normal) and
            not planned with: the CoM plan tracks the support's centre, which the feet
            (held inside the no-step half-planes) keep off the surfaces.
    """

    def __init__(self, robot: RobotConfig | None = None, gait: GaitConfig | None = None,
                 config: SupportHoldConfig | None = None,
                 no_step_half_planes: tuple[NoStepHalfPlane, ...] | list = (),
                 initial_footholds: Footholds | None = None,
                 body_half_planes: tuple[NoStepHalfPlane, ...] | list = ()):
        self._robot = copy.deepcopy(robot or RobotConfig()).validate()
        self._gait = copy.deepcopy(gait or GaitConfig()).validate()
        self._config = copy.deepcopy(config or SupportHoldConfig()).validate()
        self._schedule = GaitSchedule.from_config(self._gait, self._config)
        self._N, self._T = self._config.horizon_steps, self._config.period_s
        self._height = self._robot.com_height_m
        for index, half_plane in enumerate(body_half_planes):
            validated_half_plane(f"body_half_planes[{index}]", half_plane)
        half_planes = [validated_half_plane(f"no_step_half_planes[{index}]", half_plane)
                       for index, half_plane in enumerate(no_step_half_planes)]
        self._initial_footholds = checked_initial_footholds(self._gait, initial_footholds,
                                                            half_planes)
        self._half_box = 0.5 * np.array([self._robot.foot_length_m, self._robot.foot_width_m])
        pred = prediction_matrices(self._T, self._N, self._height)
        self._pred = pred
        cfg = self._config
        hessian = (cfg.jerk_weight * np.eye(self._N)
                   + cfg.zmp_weight * pred.zmp_jerk.T @ pred.zmp_jerk
                   + cfg.velocity_weight * pred.velocity_jerk.T @ pred.velocity_jerk)
        self._cholesky = np.linalg.cholesky(hessian)

    # ------------------------------------------------------------ the protocol
    def standing_plan(self, time_s: float, com_state, footholds: Footholds,
                      status: str = "standing") -> WalkingPlan:
        x0 = com_state_array(com_state)
        tick = self._schedule.tick_of(time_s)
        return self._plan(tick, x0, np.zeros((self._N, 2)), footholds, 0, status, 0.0,
                          failed=True)

    def solve(self, time_s: float, com_state, footholds: Footholds, reach_delay_steps: int,
              velocity_command_xy=(0.0, 0.0),
              previous_plan: WalkingPlan | None = None,
              hand_out_of_reach: bool = False) -> WalkingPlan:
        # One polygon, the real foot: hand_out_of_reach changes nothing here.
        tick = self._schedule.tick_of(time_s)
        x0 = com_state_array(com_state)
        start = time.perf_counter()
        reference = self._support_centers(tick, footholds)
        pred, cfg = self._pred, self._config
        jerk = np.zeros((self._N, 2))
        for axis in range(2):
            state = x0[:, axis]
            gradient = (cfg.zmp_weight * pred.zmp_jerk.T
                        @ (pred.zmp_state @ state - reference[:, axis])
                        + cfg.velocity_weight * pred.velocity_jerk.T
                        @ (pred.velocity_state @ state))
            half = np.linalg.solve(self._cholesky, -gradient)
            jerk[:, axis] = np.linalg.solve(self._cholesky.T, half)
        elapsed = time.perf_counter() - start
        if not np.all(np.isfinite(jerk)):
            status = "fallback: non-finite jerk"
            if previous_plan is None:
                return self.standing_plan(time_s, x0, footholds, status=status)
            return self.shift_plan(previous_plan, footholds, status=status)
        return self._plan(tick, x0, jerk, footholds, int(reach_delay_steps), "solved", elapsed,
                          failed=False)

    # ----------------------------------------------------------------- helpers
    def _support_centers(self, tick: int, footholds: Footholds) -> np.ndarray:
        """(N, 2) support centre (m) at sample k, time ``(tick + k + 1) T``."""
        schedule = self._schedule
        C, nd = schedule.cycle_ticks, schedule.double_support_ticks
        centers = np.zeros((self._N, 2))
        for k in range(self._N):
            gait_tick = tick + k + 1 - schedule.offset_ticks
            if gait_tick < 0:
                centers[k] = 0.5 * (footholds.left_xy + footholds.right_xy)
                continue
            q, r = divmod(gait_tick, C)
            if r >= nd:
                centers[k] = footholds.of(schedule.side_of_footstep(q))
            elif q == 0:
                centers[k] = 0.5 * (footholds.left_xy + footholds.right_xy)
            else:
                centers[k] = footholds.of(schedule.side_of_footstep(q - 1))
        return centers

    def _plan(self, tick, x0, jerk, footholds, delay, status, solve_time, failed):
        N, T, schedule = self._N, self._T, self._schedule
        position, velocity, acceleration, zmp, initial = self._com_trajectory(x0, jerk)
        gait = schedule.state(tick * T)
        centers = self._support_centers(tick, footholds)
        horizon_end = (tick + N) * T
        footsteps = []
        index = schedule.cycle_of_tick(tick) + 1
        while True:
            liftoff, touchdown = schedule.footstep_times(index)
            if touchdown > horizon_end + 1e-9:
                break
            side = schedule.side_of_footstep(index)
            footsteps.append(Footstep(footholds.of(side).copy(), side, liftoff, touchdown))
            index += 1
        stance_side = gait["stance_side"]
        return WalkingPlan(
            start_time_s=tick * T, period_s=T, sample_times_s=(tick + 1 + np.arange(N)) * T,
            initial_com_state=initial, com_jerk_xy=np.array(jerk, dtype=float),
            com_position=position, com_velocity=velocity, com_acceleration=acceleration,
            zmp=zmp, slack=np.zeros((N, 2)), zmp_lower=centers - self._half_box,
            zmp_upper=centers + self._half_box, support_center_xy=centers,
            footsteps=tuple(footsteps), stance_side=stance_side,
            stance_position_xy=footholds.of(stance_side).copy(),
            other_foot_position_xy=footholds.of(other_side(stance_side)).copy(),
            in_double_support=gait["in_double_support"], gait_phase=gait["gait_phase"],
            reach_delay_steps=delay, status=status, solve_time_s=float(solve_time),
            failed=bool(failed),
        )

