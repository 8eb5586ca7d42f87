"""``WholeBodyController``: the 1 kHz whole-body inverse-dynamics controller (Sec. V-C).

A thin LeafSystem over ``kinematics`` (plant quantities once per tick, from Drake or,
with ``dynamics: pinocchio``, from ``pinocchio_kinematics``), ``tasks`` (the
named, weighted tasks: the configuration's task groups build them once, in order, into
one ``TaskStack`` that a tick fills in a loop) and ``qp`` (assembly + daqp). A periodic
discrete update runs one tick and stores the actuation in discrete state, so the
``actuation`` output only reads state (a zero-order hold, no direct feedthrough from the
plant state).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import contiguous_index, require_finite_array
from drake_handmpc.hand.command import HandCommand, HandMode
from drake_handmpc.whole_body.clearance import ArmClearance
from drake_handmpc.whole_body.config import WholeBodyControllerConfig
from drake_handmpc.whole_body.hand_force import within_cone_and_limit, within_measured_cone
from drake_handmpc.whole_body.kinematics import RobotFrames, TickKinematics, compute_kinematics
from drake_handmpc.whole_body.qp import InverseDynamicsQp
from drake_handmpc.whole_body.status import (
    C_CONSEC,
    C_EXITFLAG,
    C_FAILS,
    C_FIRST_FAILURE_S,
    C_GRAVITY,
    C_ITER,
    C_OUTCOME,
    C_SOLVES,
    NUM_COUNTERS,
    TIMING_COLUMNS,
    TickOutcome,
    initial_counters,
    status_from_counters,
)
from drake_handmpc.whole_body.support import LEFT, RIGHT, support_phase_from_plan
from drake_handmpc.whole_body.tasks.base import (
    TaskModel,
    TaskStack,
    TickReferences,
    yaw_of,
    yaw_rotation,
)

MAX_TIMING_SAMPLES = 30_000  # a ring: the last 30 s at 1 kHz (1.2 MB per context)


_HAND_MODES = {int(mode): mode for mode in HandMode}


# ``swing_memory`` group: per foot [in_stance_last_tick, x, y, z, yaw].
_SWING_STRIDE = 5
# Offsets in the ``memory`` discrete state group.
_MEMORY_SWING = NUM_COUNTERS
_MEMORY_LAST_GOOD = _MEMORY_SWING + 2 * _SWING_STRIDE


_IDENTITY3 = np.eye(3)
_IDENTITY3.setflags(write=False)


class _Scratch:
    """Per-context scratch: the plant context, kinematics, task rows, QP buffers, timings.

    The task stack is laid out once from the controller's tasks (``TaskStack.for_tasks``):
    the fixed tasks' rows first (the posture task and, with the centroidal shortcut, the
    pelvis orientation), whose Gram matrix is cached, so a tick only refreshes their
    targets. ``refs`` are the tick's task references, overwritten every tick.
    ``ports_with_value`` remembers the optional input ports found connected or fixed (a
    port never loses its value), so each tick evaluates them once instead of
    ``HasValue`` then ``Eval``.
    """

    def __init__(self, plant, qp: InverseDynamicsQp, tasks, dynamics_model=None):
        self.plant_context = plant.CreateDefaultContext()
        # This tick's clearance rows C vdot >= b (room for the QP's max_clearance_rows).
        self.clearance_C = np.zeros((qp.max_clearance_rows, plant.num_velocities()))
        self.clearance_b = np.zeros(qp.max_clearance_rows)
        # Ticks with at least one clearance row, and ticks whose QP failed with them and
        # was solved again without (deterministic counts, like the clipped ticks).
        self.clearance_ticks = 0
        self.clearance_dropped_ticks = 0
        # Pinocchio's per-context data when the controller's dynamics are "pinocchio".
        self.dynamics_data = None if dynamics_model is None else dynamics_model.allocate()
        self.kin = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
        self.buffers = qp.allocate()
        self.stack = TaskStack.for_tasks(tasks, plant.num_velocities())
        self.refs = TickReferences(plant_context=self.plant_context)
        self.ports_with_value = set()
        # Ticks whose "feedback" hand torque took the actuation past its limits (then
        # clipped: the QP did not plan for it); wall-clock free, so deterministic.
        self.feedback_clipped_ticks = 0
        # The "in_qp" hand normal-force bound of this tick, N.
        self.hand_max_normal_force_n = 0.0
        # The chosen candidate's mu this tick (0: none; the feedback's cone limit is off).
        self.hand_mu = 0.0
        # Wall times per tick (not state: they must not make simulations differ).
        self.timings = np.zeros((MAX_TIMING_SAMPLES, len(TIMING_COLUMNS)))
        self.num_timings = 0


class WholeBodyController(LeafSystem):
    """Whole-body inverse dynamics QP at 1 kHz with the paper's hand-force feedback.

    .. pydrake_system::

        name: WholeBodyController
        input_ports:
        - robot_state
        - com_desired
        - footstep_plan
        - hand_command
        - hand_force_measured
        output_ports:
        - actuation
        - controller_status
        - desired_accelerations

    Inputs:
        robot_state: the plant's state ``[q; v]`` (size nq + nv of ``plant``).
        com_desired: (9) CoM position (m), velocity (m/s), acceleration (m/s^2), world.
        footstep_plan: abstract ``walking.plan.FootstepPlan``; unconnected or None means
            double support at the current feet.
        hand_command: abstract :class:`~drake_handmpc.hand.command.HandCommand` for the
            palm: its mode, its ``target_W`` the palm target (m, world; reaching,
            releasing and in contact), its ``force_desired_W`` the desired force ON the
            robot at the palm (N, world) and its candidate's normal (toward the robot)
            the "in_qp" friction pyramid's axis (no candidate: the direction of the
            desired force). Unconnected means idle.
        hand_force_measured: (3) measured force ON the robot at the palm, N, world
            (the paper's f_c hat; used by the "feedback" mode).

    Outputs:
        actuation: (na) actuator efforts in actuator order (``MakeActuationMatrix``), N m.
        controller_status: abstract ``ControllerStatus``.
        desired_accelerations: (nv) the QP's generalized accelerations of the last tick.

    The hand force law in "feedback" mode (paper, Sec. V-C) is
    ``u = u_qp - B^T J_H^T (f_d + P (f_d - f_measured))``, with f the force ON the robot
    (so the robot pushes the wall with -f_d); the QP itself then plans without the hand
    force, as in the paper. With ``feedback_force_in_dynamics`` "desired" or "measured"
    (ours) the QP's equations of motion carry that force (the measured one clipped to the
    candidate's cone and limit) as a known force at the palm, its torques then include
    ``-B^T J_H^T`` of it, and only the law's remainder is added after the QP. In "in_qp"
    mode the hand force is a QP variable in its
    friction pyramid (its normal bounded by the command's candidate's
    ``max_normal_force``, else ``hand_max_normal_force_n``), the palm is held at zero
    acceleration and ``||f - f_d||^2`` is penalized. A failed solve (or non-finite
    input) holds the previous actuation for ``fallback_hold_ticks`` ticks, then
    switches to gravity compensation with joint damping; every failure is counted. The
    output is never NaN.

    With ``surface_boxes`` and ``clearance_points`` (and ``arm_clearance.enabled``) the QP
    also keeps those points (the elbows) off the boxes
    (:mod:`~drake_handmpc.whole_body.clearance`, ours); a tick whose QP fails with these
    rows is solved again without them and counted (``clearance_dropped_ticks``).
    """

    def __init__(self, plant, config: WholeBodyControllerConfig, q_nominal, sole_corners_S,
                 *, hand: str, model_instance_name: str = "humanoid", surface_boxes=(),
                 clearance_points=()):
        """
        Args:
            plant: the finalized MultibodyPlant the controller drives (not owned; its
                own context lives in this system's scratch).
            config: validated here.
            q_nominal: (nq) nominal positions, the posture task's target, rad / m.
            sole_corners_S: (4, 3) sole-corner contact points in the sole frame, m.
            hand: "left" or "right", the hand that makes the contact (a scenario's
                ``hand.side``); the other arm is the free arm.
            model_instance_name: the humanoid's model instance.
            surface_boxes: the environment's surfaces as world boxes
                (:class:`~drake_handmpc.environment.surface.SurfaceBox`), fixed.
            clearance_points: :class:`~drake_handmpc.whole_body.clearance.ClearancePoint`
                sequence, the points kept off ``surface_boxes``.
        """
        super().__init__()
        if not isinstance(config, WholeBodyControllerConfig):
            raise ConfigError(f"config={config!r} must be a WholeBodyControllerConfig")
        config = dataclasses.replace(config).validate()  # a private copy
        frames = RobotFrames.from_plant(plant, sole_corners_S, hand, model_instance_name)
        nq, nv = plant.num_positions(), plant.num_velocities()
        q_nominal = require_finite_array("q_nominal", q_nominal, (nq,))
        B = plant.MakeActuationMatrix()
        na = B.shape[1]
        self._plant = plant
        self._config = config
        self._frames = frames
        self._nq, self._nv, self._na = nq, nv, na
        self._torque_limits = config.torque_limit_scale * frames.effort_limits
        self._negative_torque_limits = -self._torque_limits
        self._B_T = B.T.copy()
        self._actuated_v = contiguous_index(frames.actuated_v_index)
        # The task stack: one task per configuration group, in field order, the fixed
        # ones (constant J and weight) moved first.
        model = TaskModel(
            plant=plant, frames=frames, q_nominal=q_nominal.copy(),
            actuated_q_index=contiguous_index(frames.actuated_q_index),
            actuated_v_index=self._actuated_v, actuated_selection=self._B_T.copy(),
        )
        tasks = [group.build(name, model) for name, group in config.task_groups()]
        self._tasks = tuple(sorted(tasks, key=lambda task: not task.fixed))  # stable
        self._clearance = None
        if config.arm_clearance.enabled and surface_boxes and clearance_points:
            self._clearance = ArmClearance(plant, clearance_points, surface_boxes,
                                           config.arm_clearance, frames.model_instance)
        self._qp = InverseDynamicsQp(
            B, self._torque_limits, frames.sole_corners_S, config.foot_friction_mu,
            config.hand_friction_mu, config.qp_iteration_limit,
            max_clearance_rows=0 if self._clearance is None else self._clearance.max_rows,
        )
        self._quaternion_start = _floating_quaternion_start(plant, model_instance_name)
        self._dynamics_model = None
        if config.dynamics == "pinocchio":
            from drake_handmpc.whole_body.pinocchio_kinematics import PinocchioModel

            self._dynamics_model = PinocchioModel(plant, frames)

        # Inputs.
        self._robot_state = self.DeclareVectorInputPort("robot_state", nq + nv)
        self._com_desired = self.DeclareVectorInputPort("com_desired", 9)
        self._footstep_plan = self.DeclareAbstractInputPort(
            "footstep_plan", AbstractValue.Make(None)
        )
        self._hand_command = self.DeclareAbstractInputPort(
            "hand_command", AbstractValue.Make(HandCommand.idle()))
        self._hand_force_measured = self.DeclareVectorInputPort("hand_force_measured", 3)

        # State: the stored actuation, the accelerations (both read by output ports), and
        # one ``memory`` group [counters | swing liftoff memory | last good u; have_one]
        # (one group: the tick fetches one writable view instead of three).
        self._actuation_state = self.DeclareDiscreteState(na)
        memory_initial = np.zeros(_MEMORY_LAST_GOOD + na + 1)
        memory_initial[:NUM_COUNTERS] = initial_counters()
        memory_initial[_MEMORY_SWING] = 1.0  # both feet start in stance
        memory_initial[_MEMORY_SWING + _SWING_STRIDE] = 1.0
        self._memory = self.DeclareDiscreteState(memory_initial)
        self._accelerations = self.DeclareDiscreteState(nv)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=config.control_period_s, offset_sec=0.0, update=self._tick
        )

        # Scratch, never invalidated (nothing_ticket): the tick owns its contents.
        self._scratch = self.DeclareCacheEntry(
            description="whole_body_scratch",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(
                    _Scratch(plant, self._qp, self._tasks, self._dynamics_model)),
                calc=lambda context, value: None,
            ),
            prerequisites_of_calc={self.nothing_ticket()},
        )

        # Outputs read state only.
        self._actuation = self.DeclareStateOutputPort("actuation", self._actuation_state)
        self._status = self.DeclareAbstractOutputPort(
            "controller_status",
            alloc=lambda: AbstractValue.Make(status_from_counters(initial_counters())),
            calc=self._calc_status,
            prerequisites_of_calc={self.discrete_state_ticket(self._memory)},
        )
        self._desired_accelerations = self.DeclareStateOutputPort(
            "desired_accelerations", self._accelerations
        )

    # ----------------------------------------------------------------- accessors
    @property
    def config(self) -> WholeBodyControllerConfig:
        return dataclasses.replace(self._config)

    @property
    def tasks(self) -> tuple:
        """The task stack's tasks, in row order (fixed tasks first)."""
        return self._tasks

    @property
    def torque_limits(self) -> np.ndarray:
        """(na,) effort bounds used by the QP and the final clip, N m."""
        return self._torque_limits.copy()

    def set_last_good_actuation(self, context, u) -> None:
        """Seeds what the first fallback holds: ``u`` (na,) as the last good actuation,
        N m (for tests and tools; finite values only)."""
        u = require_finite_array("u", u, (self._na,))
        memory = context.get_mutable_discrete_state(self._memory).get_mutable_value()
        memory[_MEMORY_LAST_GOOD: _MEMORY_LAST_GOOD + self._na] = u
        memory[_MEMORY_LAST_GOOD + self._na] = 1.0

    def tick_timings(self, context) -> np.ndarray:
        """(ticks, 5) wall times of the ticks so far (at most the last
        ``MAX_TIMING_SAMPLES``, oldest first), columns ``TIMING_COLUMNS`` (inputs,
        kinematics, assembly, solve, total), seconds."""
        scratch = self._get_scratch(context)
        count = scratch.num_timings
        if count <= MAX_TIMING_SAMPLES:
            return scratch.timings[:count].copy()
        split = count % MAX_TIMING_SAMPLES
        return np.vstack([scratch.timings[split:], scratch.timings[:split]])

    def clearance_ticks(self, context) -> tuple[int, int]:
        """(ticks with clearance rows, ticks whose QP failed with them and was solved
        again without them) so far."""
        scratch = self._get_scratch(context)
        return int(scratch.clearance_ticks), int(scratch.clearance_dropped_ticks)

    def feedback_clipped_ticks(self, context) -> int:
        """Ticks so far whose "feedback" hand torque, added after the QP, took the
        actuation past its limits (the clip then changed what the QP planned)."""
        return int(self._get_scratch(context).feedback_clipped_ticks)

    def _get_scratch(self, context) -> _Scratch:
        # Eval, one binding call: the entry's calc does nothing and nothing invalidates
        # it, so Eval hands back the same (mutable) per-context object every time.
        return self._scratch.Eval(context)

    def _calc_status(self, context, output) -> None:
        counters = context.get_discrete_state(self._memory).get_value()[:NUM_COUNTERS]
        scratch = self._get_scratch(context)
        timing = None
        if scratch.num_timings:
            timing = scratch.timings[(scratch.num_timings - 1) % MAX_TIMING_SAMPLES]
        output.set_value(status_from_counters(counters, timing))

    # ---------------------------------------------------------------- the tick
    def _tick(self, context, discrete_state) -> None:
        t_enter = time.perf_counter()
        config = self._config
        # Drake hands the update its output pre-initialized with the current discrete
        # state: these groups are updated in place through writable views.
        memory = discrete_state.get_mutable_vector(self._memory).get_mutable_value()
        counters = memory[:NUM_COUNTERS]
        swing_memory = memory[_MEMORY_SWING: _MEMORY_LAST_GOOD]
        last_good = memory[_MEMORY_LAST_GOOD:]
        scratch = self._get_scratch(context)
        t = context.get_time()

        x = self._robot_state.Eval(context)
        com_desired = self._com_desired.Eval(context)
        mode, hand_target, f_desired, f_measured, normal = self._hand_inputs(context, scratch)
        plan = self._plan_or_none(context, scratch)
        # A sum is finite iff every term is (overflow of finite terms: treated as bad);
        # idle hand inputs are the zero constants.
        total = float(x.sum() + com_desired.sum())
        if mode != HandMode.IDLE:
            total += float(hand_target.sum() + f_desired.sum() + f_measured.sum()
                           + normal.sum())
        inputs_ok = math.isfinite(total)
        x = np.array(x)  # one private copy; q and v are views of it
        q = x[: self._nq]
        v = x[self._nq:]
        if inputs_ok and self._quaternion_start is not None:
            start = self._quaternion_start
            w, qx, qy, qz = q[start: start + 4].tolist()
            norm = math.sqrt(w * w + qx * qx + qy * qy + qz * qz)
            inputs_ok = norm > 1e-6
            if inputs_ok and norm != 1.0:
                q[start: start + 4] = (w / norm, qx / norm, qy / norm, qz / norm)

        u = None
        accelerations = None
        # This tick's row of the timing ring (zeroed: a failed tick has no parts).
        timing = scratch.timings[scratch.num_timings % MAX_TIMING_SAMPLES]
        timing.fill(0.0)
        t0 = time.perf_counter()
        timing[0] = t0 - t_enter
        if inputs_ok:
            kin = scratch.kin
            if self._dynamics_model is None:
                compute_kinematics(self._plant, scratch.plant_context, self._frames, kin,
                                   with_hand=mode != HandMode.IDLE, x=x)
            else:
                self._dynamics_model.compute(x, scratch.dynamics_data, kin,
                                             with_hand=mode != HandMode.IDLE)
                # TickReferences promises tasks a plant context at this tick's state.
                self._plant.SetPositionsAndVelocities(scratch.plant_context, x)
            t1 = time.perf_counter()
            phase = support_phase_from_plan(plan)
            self._update_swing_memory(phase, kin, swing_memory)
            hand_in_qp = config.hand_force_mode == "in_qp" and mode == HandMode.IN_CONTACT
            R_WC = _surface_frame(normal, f_desired) if hand_in_qp else _IDENTITY3
            if hand_in_qp and R_WC is None:
                hand_in_qp = False
            self._fill_tasks(scratch, kin, phase, swing_memory, com_desired, mode,
                             hand_target, hand_in_qp, t)
            feedback_in_contact = (config.hand_force_mode == "feedback"
                                   and mode == HandMode.IN_CONTACT)
            known = None
            if feedback_in_contact and config.feedback_force_in_dynamics != "none":
                known = (f_desired if config.feedback_force_in_dynamics == "desired"
                         else f_measured)
                if scratch.hand_mu > 0.0:
                    known = within_cone_and_limit(known, normal, scratch.hand_mu,
                                                   scratch.hand_max_normal_force_n)
            clearance = None
            if self._clearance is not None:
                rows = self._clearance.fill(self._plant, scratch.plant_context, v,
                                            scratch.clearance_C, scratch.clearance_b)
                if rows:
                    scratch.clearance_ticks += 1
                clearance = (scratch.clearance_C, scratch.clearance_b, rows)
            self._qp.assemble(
                scratch.buffers, kin, scratch.stack, phase.stance, hand_in_qp, f_desired,
                config.hand_force_weight, R_WC, scratch.hand_max_normal_force_n,
                config.stance_foot_kd, config.hand_position.kd,
                config.acceleration_regularization,
                config.force_regularization, config.min_corner_normal_force_n,
                known_hand_force=known, clearance=clearance,
            )
            t2 = time.perf_counter()
            solution = self._qp.solve(scratch.buffers)
            t3 = time.perf_counter()
            timing[1:4] = (t1 - t0, t2 - t1, t3 - t2)
            counters[C_SOLVES] += 1
            counters[C_EXITFLAG] = solution.exitflag
            counters[C_ITER] = solution.iterations
            if solution.clearance_dropped:
                scratch.clearance_dropped_ticks += 1
            if solution.success:  # solve() checked tau finite
                u = solution.tau
                finite = True
                if feedback_in_contact:
                    command = f_desired + config.force_feedback_gain * (f_desired - f_measured)
                    if config.feedback_cone_fraction > 0.0 and scratch.hand_mu > 0.0:
                        command = within_measured_cone(
                            command, f_measured, normal,
                            config.feedback_cone_fraction * scratch.hand_mu)
                    if known is not None:
                        command = command - known  # the QP's u carries -B^T J^T known
                    u = u - self._B_T @ (kin.J_hand.T @ command)
                    finite = bool(np.isfinite(u).all())
                    if finite and np.any(np.abs(u) > self._torque_limits):
                        scratch.feedback_clipped_ticks += 1
                if finite:
                    # In place: u is this tick's own array.
                    np.minimum(np.maximum(u, self._negative_torque_limits, out=u),
                               self._torque_limits, out=u)
                    accelerations = solution.vdot
                else:
                    u = None
        if u is not None:
            counters[C_OUTCOME] = TickOutcome.QP
            counters[C_CONSEC] = 0
            last_good[: self._na] = u
            last_good[self._na] = 1.0
        else:
            counters[C_FAILS] += 1
            counters[C_CONSEC] += 1
            if counters[C_FIRST_FAILURE_S] < 0.0:
                counters[C_FIRST_FAILURE_S] = t
            if last_good[self._na] > 0.0 and counters[C_CONSEC] <= config.fallback_hold_ticks:
                counters[C_OUTCOME] = TickOutcome.HOLD_PREVIOUS
                u = last_good[: self._na].copy()
            else:
                counters[C_OUTCOME] = TickOutcome.GRAVITY_COMPENSATION
                counters[C_GRAVITY] += 1
                u = self._gravity_compensation(scratch, q, v, inputs_ok)
        discrete_state.get_mutable_vector(self._actuation_state).SetFromVector(u)
        accelerations_state = discrete_state.get_mutable_vector(self._accelerations)
        if accelerations is None:
            accelerations_state.SetZero()
        else:
            accelerations_state.SetFromVector(accelerations)
        timing[4] = time.perf_counter() - t_enter
        scratch.num_timings += 1

    @staticmethod
    def _has_value(port, context, scratch) -> bool:
        """``port.HasValue``, remembered once true (connected or fixed ports keep it)."""
        if port in scratch.ports_with_value:
            return True
        if port.HasValue(context):
            scratch.ports_with_value.add(port)
            return True
        return False

    def _hand_inputs(self, context, scratch):
        """Hand mode, palm target, desired and measured force, surface normal; an
        unconnected command reads as idle (zeros).

        Only what the mode needs is evaluated (``HasValue`` and ``Eval`` pull the upstream
        systems, e.g. the wrist sensor's contact query): idle reads the command only; the
        measured force and the surface normal are read in contact only.
        """
        zeros = np.zeros(3)
        scratch.refs.hand_normal.fill(0.0)  # the tasks' chosen-candidate normal
        if not self._has_value(self._hand_command, context, scratch):
            return HandMode.IDLE, zeros, zeros, zeros, zeros
        command = self._hand_command.Eval(context)
        mode = _HAND_MODES.get(int(command.mode), HandMode.IDLE)
        if mode == HandMode.IDLE:
            return mode, zeros, zeros, zeros, zeros
        hand_target = np.array(command.target_W, dtype=float)
        if command.candidate is not None:
            scratch.refs.hand_normal[:] = command.candidate.normal
        if mode != HandMode.IN_CONTACT:
            return mode, hand_target, zeros, zeros, zeros
        f_desired = np.array(command.force_desired_W, dtype=float)
        feedback = self._config.hand_force_mode == "feedback"
        f_measured = zeros
        if feedback and self._has_value(self._hand_force_measured, context, scratch):
            f_measured = np.array(self._hand_force_measured.Eval(context))
        normal = zeros
        scratch.hand_max_normal_force_n = self._config.hand_max_normal_force_n
        scratch.hand_mu = 0.0
        if command.candidate is not None and (
                not feedback or self._config.feedback_cone_fraction > 0.0
                or self._config.feedback_force_in_dynamics != "none"):
            normal = np.array(command.candidate.normal, dtype=float)
            scratch.hand_mu = float(command.candidate.mu)
        if command.candidate is not None:
            # The candidate's own limit, the one the planner planned within.
            scratch.hand_max_normal_force_n = float(command.candidate.max_normal_force)
        return mode, hand_target, f_desired, f_measured, normal

    def _plan_or_none(self, context, scratch):
        if not self._has_value(self._footstep_plan, context, scratch):
            return None
        return self._footstep_plan.Eval(context)

    def _update_swing_memory(self, phase, kin, memory) -> None:
        """Records each sole's pose at the tick it leaves stance."""
        for foot in (LEFT, RIGHT):
            base = foot * _SWING_STRIDE
            if not phase.stance[foot] and memory[base] > 0.5:
                memory[base + 1: base + 4] = kin.p_WS[foot]
                memory[base + 4] = yaw_of(kin.R_WS[foot])
            memory[base] = 1.0 if phase.stance[foot] else 0.0

    def _fill_tasks(self, scratch, kin, phase, swing_memory, com_desired, mode, hand_target,
                    hand_in_qp, t) -> None:
        """Sets this tick's task references and fills the stack (a loop over the tasks)."""
        refs = scratch.refs
        refs.t = t
        refs.plant_context = scratch.plant_context
        refs.com_desired = com_desired
        refs.phase = phase
        if phase.swing_foot is not None:
            base = phase.swing_foot * _SWING_STRIDE
            refs.swing_start_position[:] = swing_memory[base + 1: base + 4]
            refs.swing_start_yaw = float(swing_memory[base + 4])
        refs.hand_tracking = mode != HandMode.IDLE and not hand_in_qp
        refs.hand_in_contact = mode == HandMode.IN_CONTACT
        refs.hand_target = hand_target
        heading = 0.5 * (yaw_of(kin.R_WS[0]) + yaw_of(kin.R_WS[1]))
        refs.R_heading = yaw_rotation(heading)
        scratch.stack.fill(kin, refs)

    def _gravity_compensation(self, scratch, q, v, state_ok) -> np.ndarray:
        """``-B^T tau_g(q) - d v_actuated``, clipped; zeros if the state is unusable."""
        if not state_ok:
            return np.zeros(self._na)
        plant_context = scratch.plant_context
        self._plant.SetPositions(plant_context, q)
        tau_g = self._plant.CalcGravityGeneralizedForces(plant_context)
        u = -(self._B_T @ tau_g) - self._config.fallback_joint_damping * (
            v[self._actuated_v]
        )
        u = np.clip(u, -self._torque_limits, self._torque_limits)
        return u if np.all(np.isfinite(u)) else np.zeros(self._na)


def _surface_frame(normal: np.ndarray, f_desired: np.ndarray):
    """``[b t n]`` with n the unit surface normal (toward the robot), or None."""
    n = np.asarray(normal, dtype=float)
    if np.linalg.norm(n) < 1e-9:
        n = np.asarray(f_desired, dtype=float)
    norm = np.linalg.norm(n)
    if not np.isfinite(norm) or norm < 1e-9:
        return None
    n = n / norm
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    b = np.cross(helper, n)
    b /= np.linalg.norm(b)
    t = np.cross(n, b)
    return np.column_stack([b, t, n])


def _floating_quaternion_start(plant, model_instance_name: str):
    """Position index of the floating base quaternion, or None if the base is welded."""
    instance = plant.GetModelInstanceByName(model_instance_name)
    pelvis = plant.GetBodyByName("pelvis", instance)
    if pelvis.is_floating_base_body() and pelvis.has_quaternion_dofs():
        return pelvis.floating_positions_start()
    return None
