"""The LIPM walking MPC (paper Sec. IV-A, after Herdt et al. 2010): CoM, footsteps, ZMP slack.

Problem -> QP -> plan: this module states the problem, builds and solves it and
assembles the plan (about 520 lines, a third of them the derivations below, kept next to
the rows they justify); the QP's variable layout, its structure per gait phase and
its vectors per tick are in ``walking.lipm_qp``, the solvers in
``walking.backends``. Per axis the decision variables are the CoM jerk over the
horizon (N), the positions of the footsteps that touch down inside the horizon,
and the ZMP slack S_k (N). The ZMP constraint is written as the paper writes it::

    Z_lo - S_k <= Z_lipm,k <= Z_hi - S_k        k = 1 .. N

with ``[Z_lo, Z_hi]`` the conservative support box (the foot box scaled by
``mpc.support_polygon_scale`` about the foot centre). Comparing with paper
eq. 6, ``Z_lo - Delta Z <= Z_lipm <= Z_hi - Delta Z``, the ZMP shift a hand
force must produce is exactly **Delta Z = S** (not -S): the slack trajectory of
a plan is the Delta Z trajectory Stage 2 plans the hand force for. S_k = 0 for
the first N_D steps (``reach_delay_steps``).

Gait: fixed timing in integer MPC steps, kept by the one gait clock,
:class:`drake_handmpc.walking.gait.GaitSchedule` (cycle q starts with footstep q
touching down, double support first, then footstep q - 1 lifts off).

Double support: at a ZMP sample in double support the ZMP is bounded by the
conservative box of the foot that is about to lift off (the previous stance
foot); the transfer to the new stance foot happens during the last
double-support interval, while both feet are on the ground. That region is a
subset of the convex hull of both feet, so it is conservative.

Start: the walk begins with ``gait.initial_double_support_s`` of double support
(its last ``double_support_s`` is cycle 0's). Before cycle 0 the ZMP may lie in
the axis-aligned box spanning both feet's conservative boxes, which is their
convex hull when the feet stand side by side (the default start). With the
paper's 0.1 scale the single-support ZMP is pinned within a few millimetres of
the foot centre, so the CoM must already swing over the first stance foot when
the other lifts off: a 0.1 s start is infeasible without slack.

Cost per axis (weights in :class:`MpcConfig`): jerk, CoM velocity minus the
command, ZMP minus the centre of its support foot, slack, and each footstep's
offset from the previous foot minus the nominal stride (``v_cmd * cycle`` plus
+-``nominal_step_width_m`` in y) and, with ``lateral_path_weight`` > 0 (not in the
paper), each footstep's lateral distance from its place beside the walking path (the
line along x through the initial stance's mid point, moved by the commanded lateral
velocity times the touchdown time; the place +-``nominal_step_width_m`` / 2 from it).

No-step half-planes: each :class:`NoStepHalfPlane` ``(n, d)`` requires every
planned footstep centre p (world xy) to satisfy ``n . p >= d``; n points from
the forbidden side into the allowed side. A wall whose face is the line
``n . p = w`` with feet kept 0.35 m away is ``NoStepHalfPlane(n, w + 0.35)``.

Terminal capture constraint (``MpcConfig.terminal``: ``capture``, the default;
not in the paper, which plans over a finite horizon only; ``none`` is the
paper's Stage 1 exactly, with no terminal rows and no virtual footstep): with a
horizon of 1.6 s and a gait cycle of 1.1 s, a plan that "falls toward the wall
and catches itself with the next, wall-limited step" looks feasible with
almost no slack, because nothing after sample N is checked; the slack then
rises only when the fall is too close to stop. So one *virtual footstep* V
(two more variables, x and y) is added after the horizon and the capture point
at the horizon end, ``xi_N = c_N + v_N / omega`` (omega = sqrt(g / h)), must lie
in V's conservative box shifted by the last slack::

    V - half <= xi_N + S_N <= V + half

i.e. a robot standing on V with the hand shift held at Delta Z = S_N from then
on can keep its LIPM ZMP at xi_N forever. V obeys the no-step half-planes and
the kinematic limits relative to the reference footstep R, the footstep that
has landed last by the horizon end (the current stance foot or a footstep
variable): ``|V_x - R_x| <= max_step_length_m`` and ``0 <= s (V_y - R_y) <=
max_step_width_m`` with s = +1 if V is a left foot, -1 if right. The lower
width bound is 0, not ``min_step_width_m``: "stay on R" (V = R) must count as
capturable, or walking in place (xi_N near R late in a single support) would
need slack. The region is the one-step capture region of a robot at rest; the
divergence of xi while V is still in the air is left out (it would multiply the
constraint by up to e^(omega * 1.1 s) ~ 50 depending on the phase). V carries
a tiny cost (weight ``_VIRTUAL_FOOTSTEP_WEIGHT``) pulling it to R, only so the QP
stays strictly convex; it is not a planned footstep (not in
``WalkingPlan.footsteps``).

The slack in the capture mode: one hand shift from N_D on. The hand's force is
one force held over the contact, so its ZMP shift is one Delta Z, not a free
sample-by-sample trajectory; the capture mode therefore asks for a single S per
axis from step N_D on (rows ``S_k - S_{k+1} = 0`` for k >= N_D, bounded per tick;
S_k = 0 before N_D by its bounds). Once the hand is on the surface (N_D = 0) the
slack is per sample again: a shift held over the whole horizon would make the
lean ``c = V - S`` the plan's equilibrium and the hand would never let go;
per sample, the plan lets the shift decay to the release. Why the constant and not per-sample slack:
with ``dxi/dt = omega (xi - Z_lipm)`` and ``Z_lipm = Z_feet - S``, slack at step
k moves xi_N by about ``S_k (exp(omega (N - k) T) - 1)``, so with per-sample
slack the least-squares allocation concentrates it at k = N_D, where it reaches
the ``max_slack_m`` safeguard long before the need does. With one S held over
the last ``N - N_D`` steps the smallest shift that makes the state capturable
is, exactly for this discrete model,
:func:`drake_handmpc.walking.minimal_capture_shift`: ``S = -e / G``, e the
capture-point error of the stepping-only plan (N_D = N) outside its virtual
footstep's box, ``G = 1 - r_u P_zu^-1 w`` from the prediction matrices (the
terminal row holds ``xi_N + S``; the derivation is in
:mod:`drake_handmpc.walking.capture_shift`). The slack weight (1e6 against
weights of order 1-100) makes the QP's S that minimum: measured equal to
1e-15 relative at every N_D = 1..15 on pushed reduced-model states while the
CoM keep-out rows below are inactive, and larger where they bind (the shift
moves the CoM). S is then continuous in the state (a strictly convex QP's
solution is a continuous, piecewise-affine function of x0), grows in
proportion to the push (e grows linearly with the push's impulse), and stays
below the bound unless ``|e / G|`` exceeds ``max_slack_m``.
The hard terminal constraint holds xi_N + S, i.e. the shift is assumed to stay
while the robot stands on V: the hand keeps the shift it is asked for.

CoM keep-out (capture mode, when the planner is given ``body_half_planes``,
as both plants' walls give it): every sample's CoM satisfies
``n . c_k >= d + mpc.body_keep_out_margin_m``. Without these rows the minimal
shift is found by letting the CoM drift up to the wall (a lean of 0.55 m was
planned past a 0.5 m clearance line), which the plant counts as a body contact;
with them the plan buys the distance with a larger S. The margin covers the
CoM's overshoot between samples and the tracking error.

Softened retry: when no S within ``max_slack_m`` makes the state capturable (or
the keep-out rows cannot be met), the solve is repeated with the terminal rows
softened by a violation E and without the keep-out rows. E is a separate
variable with the slack's weight, never part of ``plan.slack``: the hand is
asked only for S (at most the bound), never for E.

Coordinates: world frame W, z up; positions in m, velocities m/s, times s.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np

from drake_handmpc.core.config import GaitConfig, MpcConfig, RobotConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.core.validation import require_finite_array
from drake_handmpc.walking.backends import make_backend
from drake_handmpc.walking.gait import GaitSchedule, other_side
from drake_handmpc.walking.lipm_qp import (
    LipmQp,
    PhaseStructure,
)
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


class WalkingMpc(LipmPlannerBase):
    """The Stage-1 MPC: built once for a gait, solved every MPC step.

    One QP structure per gait phase (the cycle has C = single + double support
    ticks, so C structures) is built at construction; a solve only updates the
    linear cost and the bounds of the phase's QP. The QP has ``4 N + 2 m``
    variables (m = footsteps that can fall inside the horizon):
    ``[S_x, S_y, U_x, U_y, F_x, F_y]``, plus the virtual footstep ``[V_x, V_y]``
    with the terminal capture constraint (module docstring).

    Args:
        robot: mass (kg), CoM height (m), foot size (m).
        gait: timing (s) and step limits (m).
        mpc: weights, horizon, conservative polygon scale, solver.
        no_step_half_planes: footstep centres p must satisfy ``n . p >= d``.
        initial_footholds: feet at t = 0 (m); default ``(0, +-w/2)`` with w the
            nominal step width. They must satisfy the half-planes.
        body_half_planes: CoM keep-out half-planes ``n . c >= d`` (m); the capture
            mode keeps every planned CoM sample ``mpc.body_keep_out_margin_m``
            inside them (ignored by ``terminal: none``).

    Raises:
        ConfigError: on any invalid parameter, naming the field and value.
    """

    def __init__(
        self,
        robot: RobotConfig | None = None,
        gait: GaitConfig | None = None,
        mpc: MpcConfig | None = None,
        no_step_half_planes: tuple[NoStepHalfPlane, ...] | list[NoStepHalfPlane] = (),
        initial_footholds: Footholds | None = None,
        body_half_planes: tuple[NoStepHalfPlane, ...] | list[NoStepHalfPlane] = (),
    ):
        checked = validated_mpc_inputs(robot, gait, mpc, no_step_half_planes, initial_footholds)
        body = tuple(validated_half_plane(f"body_half_planes[{i}]", h)
                     for i, h in enumerate(body_half_planes))
        self._body_half_planes = body
        self._robot, self._gait, self._mpc = checked.robot, checked.gait, checked.mpc
        self._schedule = checked.schedule
        self._half_box = checked.half_box
        # The box of mpc.out_of_reach_polygon_scale (None: off), m.
        self._out_of_reach_half_box = (
            _foot_half_box(self._robot, self._mpc.out_of_reach_polygon_scale)
            if self._mpc.out_of_reach_polygon_scale > 0.0 else None)
        self._half_planes = checked.half_planes
        self._initial_footholds = checked.initial_footholds
        self._offset = self._schedule.offset_ticks
        N = self._mpc.horizon_steps
        self._N = N
        self._T = self._mpc.period_s
        self._height = self._robot.com_height_m
        self._qp = LipmQp(self._robot, self._gait, self._mpc, self._schedule, self._half_box,
                          self._half_planes,
                          body if self._mpc.terminal == "capture" else (),
                          path_lateral_m=0.5 * float(self._initial_footholds.left_xy[1]
                                                     + self._initial_footholds.right_xy[1]))
        self._m = self._qp.num_footsteps
        self._terminal = self._mpc.terminal == "capture"
        self._n = self._qp.num_variables
        self._pred = self._qp.prediction

        def phases(terminal: bool, soft: bool = False):
            return tuple(self._qp.build_phase(r, terminal, soft)
                         for r in range(self._schedule.cycle_ticks)) + tuple(
                self._qp.build_phase(tick - self._offset, terminal, soft)
                for tick in range(self._offset))

        self._phases = phases(self._terminal)
        self._backend = make_backend(self._phases, 2 * N, self._mpc)
        # With the terminal constraint, a state no plan can make capturable (a
        # push too strong for any slack <= max_slack_m) makes the QP infeasible:
        # that solve is retried with the terminal rows softened (a violation E
        # per axis, weighted like the slack; always feasible), so the plan still
        # asks for all the slack it may have instead of falling back.
        self._relaxed_phases = phases(True, soft=True) if self._terminal else None
        self._relaxed_backend = (make_backend(self._relaxed_phases, 2 * N, self._mpc)
                                 if self._terminal else None)
        self._constructor_arguments = (self._robot, self._gait, self._mpc,
                                       self.half_planes, self.initial_footholds(),
                                       tuple(NoStepHalfPlane((float(n[0]), float(n[1])),
                                                             float(d)) for n, d in body))

    def __deepcopy__(self, memo) -> WalkingMpc:
        """A fresh MPC with the same configuration and its own solver workspaces.

        Solver workspaces (daqp's C structs) cannot be copied; rebuilding costs
        ~20 ms and gives the same solutions (workspaces only warm-start).
        """
        return WalkingMpc(*copy.deepcopy(self._constructor_arguments, memo))

    # ----------------------------------------------------------------- properties
    @property
    def robot(self) -> RobotConfig:
        return copy.deepcopy(self._robot)

    @property
    def gait(self) -> GaitConfig:
        return copy.deepcopy(self._gait)

    @property
    def config(self) -> MpcConfig:
        return copy.deepcopy(self._mpc)

    @property
    def cycle_ticks(self) -> int:
        """MPC steps per gait cycle (double + single support), the schedule's."""
        return self._schedule.cycle_ticks

    @property
    def double_support_ticks(self) -> int:
        return self._schedule.double_support_ticks

    @property
    def num_variables(self) -> int:
        return self._n

    @property
    def half_planes(self) -> tuple[NoStepHalfPlane, ...]:
        return tuple(NoStepHalfPlane((float(n[0]), float(n[1])), float(d))
                     for n, d in self._half_planes)

    @property
    def conservative_half_size(self) -> np.ndarray:
        """(2,) half length and half width of the conservative box, m."""
        return self._half_box.copy()

    # ------------------------------------------------- gait clock (the schedule's)
    def side_of_footstep(self, index: int) -> str:
        """Side of footstep ``index`` (0: the first stance foot, -1: the other)."""
        return self._schedule.side_of_footstep(index)

    def tick_of(self, time_s: float) -> int:
        """The MPC step index of ``time_s`` (s); ConfigError unless on the grid."""
        return self._schedule.tick_of(time_s)

    def footstep_times(self, index: int) -> tuple[float, float]:
        """(liftoff, touchdown) of footstep ``index`` >= 1, in seconds."""
        return self._schedule.footstep_times(index)

    def gait_state(self, time_s: float) -> dict:
        """:meth:`GaitSchedule.state` at ``time_s`` (s)."""
        return self._schedule.state(time_s)

    def gait_clock(self, time_s: float) -> tuple[int, bool, float]:
        """:meth:`GaitSchedule.clock` at a finite ``time_s`` (s)."""
        return self._schedule.clock(time_s)

    # -------------------------------------------------------------------- solve
    def standing_plan(self, time_s: float, com_state, footholds: Footholds,
                      status: str = "standing") -> WalkingPlan:
        """A zero-jerk plan from ``com_state`` (the fallback when no plan exists yet).

        Args:
            time_s: start time, s (on the MPC grid).
            com_state: (3, 2) rows position, velocity, acceleration of the CoM
                (m, m/s, m/s^2), or (2, 2) without acceleration (taken as 0).
            footholds: current feet (m).
        """
        x0 = com_state_array(com_state)
        tick = self.tick_of(time_s)
        jerk = np.zeros((self._N, 2))
        return self._assemble(tick, x0, jerk, np.zeros((self._N, 2)), np.zeros((0, 2)),
                              footholds, 0, status, 0.0, failed=True)

    def solve(
        self,
        time_s: float,
        com_state,
        footholds: Footholds,
        reach_delay_steps: int,
        velocity_command_xy=(0.0, 0.0),
        previous_plan: WalkingPlan | None = None,
        hand_out_of_reach: bool = False,
    ) -> WalkingPlan:
        """Plans CoM and footsteps from the measured state.

        Args:
            time_s: current time in s, a multiple of the MPC period.
            com_state: (3, 2) rows CoM position (m), velocity (m/s), acceleration
                (m/s^2) in world xy; (2, 2) means zero acceleration.
            footholds: where the feet are now (m); the ones a landed footstep
                left, not the swing foot in the air.
            reach_delay_steps: N_D in [0, N]: S_k = 0 for k < N_D (N: no hand).
            velocity_command_xy: (2,) commanded CoM velocity, m/s.
            previous_plan: returned shifted by one step if the solve fails;
                None falls back to :meth:`standing_plan`.
            hand_out_of_reach: the hand planner's out-of-reach latch is set; with
                ``mpc.out_of_reach_polygon_scale`` > 0 the plan keeps its ZMP in the foot
                scaled by that instead of the conservative box (the plan's
                ``zmp_lower`` / ``zmp_upper`` show which).

        Returns:
            The plan; ``plan.failed`` tells a fallback. Never contains NaN.

        Raises:
            ConfigError: non-finite or misshapen inputs, N_D out of range, time
                off the MPC grid (before any solver sees them).
        """
        tick = self.tick_of(time_s)
        x0 = com_state_array(com_state)
        left = require_finite_array("footholds.left_xy", footholds.left_xy, (2,))
        right = require_finite_array("footholds.right_xy", footholds.right_xy, (2,))
        footholds = Footholds(left.copy(), right.copy())
        delay = _validated_reach_delay(reach_delay_steps, self._N)
        velocity = require_finite_array("velocity_command_xy", velocity_command_xy, (2,))

        phase_index = self._schedule.phase_index_of_tick(tick)
        phase = self._phases[phase_index]
        q0 = self._schedule.cycle_of_tick(tick)
        out_of_reach = hand_out_of_reach and self._out_of_reach_half_box is not None
        half_box = self._out_of_reach_half_box if out_of_reach else self._half_box
        linear, lower, upper = self._qp.vectors(phase, q0, x0, footholds, delay, velocity,
                                                half_box)
        start = time.perf_counter()
        solution, status = self._checked_solve(self._backend, phase_index, phase, linear,
                                               lower, upper)
        if solution is None and self._relaxed_backend is not None:
            phase = self._relaxed_phases[phase_index]
            linear, lower, upper = self._qp.vectors(phase, q0, x0, footholds, delay, velocity,
                                                    half_box)
            solution, relaxed_status = self._checked_solve(
                self._relaxed_backend, phase_index, phase, linear, lower, upper)
            if solution is not None:
                violation = float(np.max(np.abs(solution[self._n:self._n + 2])))
                status = (f"solved with the terminal capture constraint softened "
                          f"(violation {violation:.3g} m; {status})")
            else:
                status = f"{status}; softened: {relaxed_status}"
        elapsed = time.perf_counter() - start
        if solution is None:
            if previous_plan is None:
                return self.standing_plan(time_s, x0, footholds, status=f"fallback: {status}")
            return self.shift_plan(previous_plan, footholds, status=f"fallback: {status}")
        N, m = self._N, self._m
        slack = solution[: 2 * N].reshape(2, N).T.copy()
        # S_k for k < N_D is bounded to [0, 0]; a solver may leave round-off (1e-29 m
        # was seen) there, so those samples are set to the exact 0 they stand for.
        slack[:delay] = 0.0
        jerk = solution[2 * N: 4 * N].reshape(2, N).T
        steps = solution[4 * N:4 * N + 2 * m].reshape(2, m).T
        virtual = solution[4 * N + 2 * m:4 * N + 2 * m + 2] if solution.size > 4 * N + 2 * m \
            else None
        return self._assemble(tick, x0, jerk, slack, steps, footholds, delay, status, elapsed,
                              failed=False, used=phase.footstep_used, virtual=virtual,
                              half_box=half_box, out_of_reach=out_of_reach)

    def _checked_solve(self, backend, phase_index: int, phase: PhaseStructure, linear, lower,
                       upper):
        """(solution or None, status): a solve whose result is finite and feasible."""
        solution, status = backend.solve(phase_index, linear, lower, upper)
        if solution is not None:
            if not np.all(np.isfinite(solution)):
                return None, f"{status}; non-finite solution"
            violation = self._qp.violation(phase, solution, lower, upper)
            if violation > _FEASIBILITY_TOLERANCE:
                return None, f"{status}; constraint violation {violation:.3g}"
        return solution, status

    def _assemble(self, tick, x0, jerk, slack, steps, footholds, delay, status, solve_time,
                  failed, used=None, virtual=None, half_box=None,
                  out_of_reach=False) -> WalkingPlan:
        N, T = self._N, self._T
        q0 = self._schedule.cycle_of_tick(tick)
        position, velocity, acceleration, zmp, initial = self._com_trajectory(x0, jerk)
        gait = self.gait_state(tick * T)
        stance_side = gait["stance_side"]
        stance = footholds.of(stance_side)
        lifting = footholds.of(other_side(stance_side))
        phase = self._phases[self._schedule.phase_index_of_tick(tick)]
        footsteps = []
        centers_of_steps = np.zeros((self._m, 2))
        for l in range(self._m):
            # A standing plan has no footsteps: hold the stance foot.
            centers_of_steps[l] = steps[l] if l < steps.shape[0] else stance
            if used is None or not used[l]:
                continue
            index = q0 + l + 1
            liftoff, touchdown = self.footstep_times(index)
            footsteps.append(Footstep(
                position_xy=steps[l].copy(),
                side=self.side_of_footstep(index),
                liftoff_time_s=liftoff,
                touchdown_time_s=touchdown,
            ))
        region_lo, region_hi, centers = self._qp.support_regions(phase, q0, footholds, half_box)
        variable = phase.support_index >= 1
        centers = centers.copy()
        centers[variable] = centers_of_steps[phase.support_index[variable] - 1]
        region_lo = region_lo.copy()
        region_hi = region_hi.copy()
        region_lo[variable] += centers[variable]
        region_hi[variable] += centers[variable]
        capture_point = None
        if virtual is not None:
            omega = np.sqrt(GRAVITY / self._height)
            capture_point = position[-1, :2] + velocity[-1, :2] / omega
            virtual = np.array(virtual, dtype=float)
        return WalkingPlan(
            start_time_s=tick * T,
            period_s=T,
            sample_times_s=(tick + 1 + np.arange(N)) * T,
            initial_com_state=initial,
            com_jerk_xy=np.array(jerk, dtype=float),
            com_position=position,
            com_velocity=velocity,
            com_acceleration=acceleration,
            zmp=zmp,
            slack=np.array(slack, dtype=float),
            zmp_lower=region_lo,
            zmp_upper=region_hi,
            support_center_xy=centers,
            footsteps=tuple(footsteps),
            stance_side=stance_side,
            stance_position_xy=stance.copy(),
            other_foot_position_xy=lifting.copy(),
            in_double_support=gait["in_double_support"],
            gait_phase=gait["gait_phase"],
            reach_delay_steps=int(delay),
            status=status,
            solve_time_s=float(solve_time),
            failed=bool(failed),
            terminal_capture_point_xy=capture_point,
            virtual_footstep_xy=virtual,
            out_of_reach_polygon=bool(out_of_reach),
        )


_FEASIBILITY_TOLERANCE = 1e-5
"""Largest constraint violation (m) a solution may show and still count as solved.

OSQP at eps 1e-5 lands within a few 1e-6 m; daqp within 1e-9."""


@dataclass(frozen=True)
class _CheckedInputs:
    """The constructor arguments of :class:`WalkingMpc`, validated and normalized."""

    robot: RobotConfig
    gait: GaitConfig
    mpc: MpcConfig
    schedule: GaitSchedule
    half_box: np.ndarray  # (2,) conservative box half length, half width, m
    half_planes: tuple  # ((unit normal (2,), offset m), ...)
    initial_footholds: Footholds


def validated_mpc_inputs(robot, gait, mpc, no_step_half_planes, initial_footholds
                         ) -> _CheckedInputs:
    """Every construction-time check of :class:`WalkingMpc`, in one place.

    Copies and validates the configurations, derives the gait schedule and the
    conservative box, normalizes the no-step half-planes and checks the initial
    footholds (default ``(0, +-w/2)``, w the nominal step width) against them.

    Raises:
        ConfigError: naming the offending field and quoting its value.
    """
    robot = copy.deepcopy(robot or RobotConfig()).validate()
    gait = copy.deepcopy(gait or GaitConfig()).validate()
    mpc = copy.deepcopy(mpc or MpcConfig()).validate()
    schedule = GaitSchedule.from_config(gait, mpc)
    half_box = _foot_half_box(robot, mpc.support_polygon_scale)
    if not np.all(half_box > 0.0):
        raise ConfigError(f"conservative polygon half sizes {half_box!r} must be > 0")
    half_planes = tuple(validated_half_plane(f"no_step_half_planes[{i}]", h)
                        for i, h in enumerate(no_step_half_planes))
    footholds = checked_initial_footholds(gait, initial_footholds, half_planes,
                                          gait.min_step_width_m)
    return _CheckedInputs(robot=robot, gait=gait, mpc=mpc, schedule=schedule,
                          half_box=half_box, half_planes=half_planes,
                          initial_footholds=footholds)


def _foot_half_box(robot, scale: float) -> np.ndarray:
    """(2,) half length and half width of the robot's foot box scaled by ``scale``, m."""
    return 0.5 * scale * np.array([robot.foot_length_m, robot.foot_width_m])


def _validated_reach_delay(value, horizon_steps: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ConfigError(f"reach_delay_steps={value!r} must be an integer")
    if not 0 <= int(value) <= horizon_steps:
        raise ConfigError(
            f"reach_delay_steps={value!r} must be in [0, horizon_steps={horizon_steps}] "
            "(N_D = N: no hand, no slack anywhere in the horizon)"
        )
    return int(value)
