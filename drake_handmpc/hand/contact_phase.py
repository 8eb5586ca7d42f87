"""The hand contact phase: making, holding and breaking the hand's contact, in one place.

The hand contact planner reasons about surface points and planned forces at its own
tick; the whole-body controller moves the palm (the hand sphere's centre) at 1 kHz.
:class:`HandContactPhase` sits between them and owns everything about the contact
itself: the palm target one hand radius (minus a press depth) out of the surface, the
guarded approach, the touch (sensed from the wrist sensor and the palm's gap, at the
controller's rate), the force ramp after it, the unloading release, and the wrist
sensor's filter. ``hand.config.ContactPhaseConfig`` holds its settings.

Sign convention: forces are the force ON the robot at the hand, world frame, N.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.scratch import declare_plant_context_scratch
from drake_handmpc.core.validation import require_nonnegative, require_positive
from drake_handmpc.hand.command import HandCommand, HandMode
from drake_handmpc.hand.config import ContactPhaseConfig
from drake_handmpc.hand.palm import is_touch, palm_goal, surface_gap
from drake_handmpc.hand.reach import minimum_jerk

# Phases of the contact (the ``contact_phase`` output's first entry).
FREE = 0  # no contact: the planner's mode passes through (guarded while reaching)
HOLDING = 1  # touched: force control, the force ramped from the touch force to the plan
UNLOADING = 2  # the planner released: the force ramps to zero with the palm held
RELEASED = 3  # unloaded: the palm leaves; no touch is detected until a new reach

# Discrete state layout.
_S_PHASE, _S_SINCE, _S_TOUCH_N = 0, 1, 2
_S_HELD = 3  # (3,) the force command when unloading began, N
_S_FILTERED = 6  # (3,) the low-passed measured force, N
_S_GOAL = 9  # (3,) where the palm touched, then where it was when unloading began, then
# where the retraction starts, m
_S_FB_MEASURED = 12  # (3,) the feedback filter's measured force, N
_S_FB_COMMAND = 15  # (3,) the feedback filter's commanded force, N
_S_REST = 18  # (3,) the planner's rest point when RELEASED began, m
_S_RETRACTING = 21  # 1 while RELEASED moves the palm from _S_GOAL to _S_REST
_S_SIZE = 22


class HandContactPhase(LeafSystem):
    """Between the hand planner and the whole-body controller: the contact itself.

    Every ``period_s`` (the controller's tick) it reads the planner's command (its
    target a surface point, its candidate the surface), the robot state and the wrist
    sensor, and keeps the phase (FREE, HOLDING, UNLOADING, RELEASED):

    - **Approach** (FREE, planner REACHING): the palm target lies ``press_depth_m``
      past the surface; within ``guard_distance_m`` of the surface the target's normal
      part is moved so the normal palm speed is servoed to
      ``sqrt(v_impact^2 + 2 a gap)`` whenever that brakes harder than the position
      task would (through the task's own kp, kd: ``task_kp``, ``task_kd``).
    - **Touch**: the filtered measured force along the normal reaches
      ``touch_force_n`` with the palm within ``touch_gap_m`` of the surface: HOLDING
      starts at once (not at the planner's next tick), ``hand_contact`` goes to 1 and
      stays 1 until the planner releases (a bounce does not end the contact).
    - **Hold** (HOLDING): mode IN_CONTACT; the force command ramps from the touch force
      (along the normal) to the planner's force over ``force_ramp_s``; until the
      planner's own IN_CONTACT tick, the plan is the touch force. The normal command
      never drops below ``hold_force_n`` (the preload that keeps the touch). The palm
      target stays where the palm touched along the surface (see
      :meth:`_holding_target`).
    - **Release** (planner RELEASING or IDLE while HOLDING): UNLOADING ramps the force
      command to zero over ``unload_s`` with the palm held where it was (ending early
      once the command is below ``touch_force_n``), then RELEASED moves the palm target
      from ``retract_lift_m`` off the surface at the palm (along the candidate's normal)
      to the planner's target (the rest point) along a minimum-jerk path over
      ``retract_s`` (mode RELEASING until it arrives, even if the planner is idle by
      then; 0: the target jumps to the rest point), then passes the planner's command
      on; no touch is detected until the planner reaches again.

    .. pydrake_system::

        name: HandContactPhase
        input_ports:
        - hand_command
        - robot_state
        - hand_force_measured
        output_ports:
        - palm_command
        - hand_contact
        - hand_force_filtered
        - contact_phase
        - hand_force_feedback

    Outputs: ``palm_command`` the controller's :class:`HandCommand` (palm target, m,
    world; force command ON the robot, N, world); ``hand_contact`` (1) 1 while HOLDING;
    ``hand_force_filtered`` (3) the low-passed measured force, N, world;
    ``contact_phase`` (2) [phase, commanded normal force N];
    ``hand_force_feedback`` (3) the measured force the controller's force feedback
    compares with the command, N, world: with a noisy sensor
    (``sensor_noise_std_n`` > 0) ``F(f_meas) + f_cmd - F(f_cmd)`` for the first-order
    filter ``F`` of time constant ``feedback_filter_s_per_n * sensor_noise_std_n``, so
    the feedback law ``f_cmd + P (f_cmd - feedback)`` acts on ``P (F(f_cmd) -
    F(f_meas))``: both sides delayed alike; otherwise the sensor as it is.

    Touch under noise: the touch threshold is ``max(touch_force_n,
    touch_noise_multiple * sigma_f)``, ``sigma_f = sensor_noise_std_n *
    sqrt(alpha / (2 - alpha))`` the noise left after the touch filter (per-tick
    alpha, white noise redrawn every tick).

    Args:
        plant: the MultibodyPlant; palm_frame: the palm (hand sphere centre) frame.
        hand_radius_m: palm to contact surface, m (> 0).
        config: :class:`~drake_handmpc.hand.config.ContactPhaseConfig`.
        press_depth_m: how far past the surface the palm target lies, m, in
            [0, hand_radius_m).
        task_kp, task_kd: the hand position task's stiffness (1/s^2) and damping (1/s)
            the guard works through.
        period_s: the update period, s (the controller's).
        sensor_noise_std_n: the wrist sensor's noise standard deviation per axis, N
            (>= 0), which sets the touch threshold's floor and the feedback filter.
    """

    def __init__(self, plant, palm_frame, hand_radius_m: float,
                 config: ContactPhaseConfig | None = None, *, press_depth_m: float = 0.0,
                 task_kp: float = 400.0, task_kd: float = 40.0, period_s: float = 0.001,
                 sensor_noise_std_n: float = 0.0):
        super().__init__()
        self._config = dataclasses.replace(config or ContactPhaseConfig()).validate()
        self._plant = plant
        self._palm_frame = palm_frame
        self._radius = require_positive("hand_radius_m", hand_radius_m)
        self._press = require_nonnegative("press_depth_m", press_depth_m)
        if self._press >= self._radius:
            raise ConfigError(f"press_depth_m={press_depth_m!r} must be < hand_radius_m="
                              f"{hand_radius_m!r}")
        self._kp = require_positive("task_kp", task_kp)
        self._kd = require_nonnegative("task_kd", task_kd)
        self._period = require_positive("period_s", period_s)
        tau = self._config.filter_time_constant_s
        self._alpha = 1.0 if tau == 0.0 else 1.0 - math.exp(-self._period / tau)
        noise = require_nonnegative("sensor_noise_std_n", sensor_noise_std_n)
        self._touch_force = max(
            self._config.touch_force_n, self._config.touch_noise_multiple * noise
            * math.sqrt(self._alpha / (2.0 - self._alpha)))
        self._tau_fb = self._config.feedback_filter_s_per_n * noise
        self._alpha_fb = (1.0 if self._tau_fb == 0.0
                          else 1.0 - math.exp(-self._period / self._tau_fb))
        nx = plant.num_positions() + plant.num_velocities()
        self._command_port = self.DeclareAbstractInputPort(
            "hand_command", AbstractValue.Make(HandCommand.idle()))
        self._state_port = self.DeclareVectorInputPort("robot_state", nx)
        self._force_port = self.DeclareVectorInputPort("hand_force_measured", 3)
        self._state = self.DeclareDiscreteState(_S_SIZE)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self._scratch = declare_plant_context_scratch(self, plant)
        depends = {self._command_port.ticket(), self._state_port.ticket(),
                   self.discrete_state_ticket(self._state), self.time_ticket()}
        self._palm_port = self.DeclareAbstractOutputPort(
            "palm_command", lambda: AbstractValue.Make(HandCommand.idle()),
            self._calc_palm_command, prerequisites_of_calc=depends)
        state_only = {self.discrete_state_ticket(self._state)}
        self._contact_port = self.DeclareVectorOutputPort(
            "hand_contact", 1, lambda c, o: o.SetAtIndex(
                0, 1.0 if self._phase(c) == HOLDING else 0.0), prerequisites_of_calc=state_only)
        self._filtered_port = self.DeclareVectorOutputPort(
            "hand_force_filtered", 3, self._calc_filtered,
            prerequisites_of_calc=state_only | {self._force_port.ticket()})
        self._phase_port = self.DeclareVectorOutputPort(
            "contact_phase", 2, self._calc_phase_vector, prerequisites_of_calc=depends)
        self._feedback_port = self.DeclareVectorOutputPort(
            "hand_force_feedback", 3, self._calc_feedback,
            prerequisites_of_calc=depends | {self._force_port.ticket()})

    # ----------------------------------------------------------------- access
    @property
    def config(self) -> ContactPhaseConfig:
        return dataclasses.replace(self._config)

    def get_hand_command_input_port(self):
        return self._command_port

    def get_robot_state_input_port(self):
        return self._state_port

    def get_hand_force_measured_input_port(self):
        return self._force_port

    def get_palm_command_output_port(self):
        return self._palm_port

    def get_hand_contact_output_port(self):
        return self._contact_port

    def get_hand_force_filtered_output_port(self):
        return self._filtered_port

    def get_hand_force_feedback_output_port(self):
        return self._feedback_port

    @property
    def touch_force_n(self) -> float:
        """The touch threshold in use, N (``touch_force_n`` or the noise floor)."""
        return self._touch_force

    @property
    def feedback_filter_time_constant_s(self) -> float:
        """The force feedback's filter time constant, s (0: unfiltered)."""
        return self._tau_fb

    def _phase(self, context) -> int:
        return int(context.get_discrete_state(self._state).get_value()[_S_PHASE])

    def _palm(self, context):
        """Palm position (3,) m and velocity (3,) m/s, world; None if the state is bad."""
        x = self._state_port.Eval(context)
        if not np.all(np.isfinite(x)):
            return None
        plant_context = self._scratch.get_mutable_cache_entry_value(
            context).GetMutableValueOrThrow()
        self._plant.SetPositionsAndVelocities(plant_context, x)
        p = self._palm_frame.CalcPoseInWorld(plant_context).translation().copy()
        v = self._palm_frame.CalcSpatialVelocityInWorld(plant_context).translational().copy()
        return p, v

    def _palm_goal(self, command: HandCommand) -> np.ndarray:
        if command.candidate is None:
            return np.array(command.target_W, dtype=float)
        return palm_goal(command.target_W, command.candidate.normal, self._radius, self._press)

    def gap(self, command: HandCommand, p_palm) -> float:
        """The hand sphere's gap to the chosen candidate's surface plane, m (< 0: pressed
        in); the command's target may lie off it (a commander's approach path)."""
        candidate = command.candidate
        return surface_gap(p_palm, candidate.position, candidate.normal, self._radius)

    # ----------------------------------------------------------------- update
    def _update(self, context, discrete_state) -> None:
        state = context.get_discrete_state(self._state).get_value().copy()
        t = context.get_time()
        config = self._config
        measured = np.asarray(self._force_port.Eval(context), dtype=float)
        mx, my, mz = measured.tolist()
        if math.isfinite(mx) and math.isfinite(my) and math.isfinite(mz):
            filtered = state[_S_FILTERED:_S_FILTERED + 3]
            state[_S_FILTERED:_S_FILTERED + 3] = filtered + self._alpha * (measured - filtered)
            if self._alpha_fb < 1.0:
                fb = state[_S_FB_MEASURED:_S_FB_MEASURED + 3]
                state[_S_FB_MEASURED:_S_FB_MEASURED + 3] = fb + self._alpha_fb * (measured - fb)
        if self._alpha_fb < 1.0:
            # The command this tick (before the phase moves on), through the same filter.
            commanded = np.array(self.palm_command(context).force_desired_W, dtype=float)
            fc = state[_S_FB_COMMAND:_S_FB_COMMAND + 3]
            state[_S_FB_COMMAND:_S_FB_COMMAND + 3] = fc + self._alpha_fb * (commanded - fc)
        command: HandCommand = self._command_port.Eval(context)
        phase = int(state[_S_PHASE])
        planner = command.mode
        if phase == FREE:
            if (planner in (HandMode.REACHING, HandMode.IN_CONTACT)
                    and command.candidate is not None):
                f_n = float(command.candidate.normal @ state[_S_FILTERED:_S_FILTERED + 3])
                palm = self._palm(context) if f_n >= self._touch_force else None
                if palm is not None and is_touch(f_n, self.gap(command, palm[0]),
                                                 self._touch_force, config.touch_gap_m):
                    state[_S_PHASE], state[_S_SINCE], state[_S_TOUCH_N] = HOLDING, t, f_n
                    state[_S_GOAL:_S_GOAL + 3] = palm[0]  # where the palm touched
        elif phase == HOLDING:
            if planner in (HandMode.RELEASING, HandMode.IDLE) or command.candidate is None:
                # _S_HELD keeps the last HOLDING command: unloading starts from it.
                palm = self._palm(context)
                if palm is not None:
                    state[_S_GOAL:_S_GOAL + 3] = palm[0]
                state[_S_PHASE], state[_S_SINCE] = UNLOADING, t
            else:
                state[_S_HELD:_S_HELD + 3] = self._holding_force(state, command, t)
        elif phase == UNLOADING:
            # Done when the ramp ends or its command falls below the touch force (a hand
            # held at the surface with almost no force chatters on it).
            n = command.candidate.normal if command.candidate is not None else np.zeros(3)
            left = (1.0 - self._unload_progress(state, t)) * float(
                n @ state[_S_HELD:_S_HELD + 3])
            if t - state[_S_SINCE] >= config.unload_s - 1e-12 or left < config.touch_force_n:
                state[_S_PHASE], state[_S_SINCE] = RELEASED, t
                retract = config.retract_s > 0.0 and planner == HandMode.RELEASING
                state[_S_RETRACTING] = 1.0 if retract else 0.0
                if retract:
                    # From where the palm is now, lifted off the surface (a target left at
                    # the unloading's pressed-in goal pressed the palm again: a second touch).
                    palm = self._palm(context)
                    start = np.array(state[_S_GOAL:_S_GOAL + 3]) if palm is None else palm[0]
                    state[_S_GOAL:_S_GOAL + 3] = start + config.retract_lift_m * n
                    state[_S_REST:_S_REST + 3] = self._palm_goal(command)
        elif (phase == RELEASED and planner == HandMode.REACHING
              and t - state[_S_SINCE] > self._period):
            # A new reach (the planner chose again): touches count again.
            state[_S_PHASE], state[_S_SINCE] = FREE, t
        discrete_state.get_mutable_vector(self._state).SetFromVector(state)

    def _holding_target(self, context, state, command: HandCommand) -> np.ndarray:
        """The palm target while holding: along the surface, where the palm touched
        (the position task's in-contact stiffness holds it there, against rolling and
        sliding); along the normal, ``hold_press_depth_m`` past the surface, or where
        the palm is now if that is deeper (no stiffness pulls it out of the surface)."""
        n = command.candidate.normal
        touched = np.array(state[_S_GOAL:_S_GOAL + 3])
        surface = (float(n @ command.candidate.position) + self._radius
                   - self._config.hold_press_depth_m)
        palm = self._palm(context)
        depth = surface if palm is None else min(surface, float(n @ palm[0]))
        return touched + (depth - float(n @ touched)) * n

    def _unload_progress(self, state, t) -> float:
        unload = self._config.unload_s
        return 1.0 if unload == 0.0 else minimum_jerk((t - state[_S_SINCE]) / unload)

    def _holding_force(self, state, command: HandCommand, t) -> np.ndarray:
        """The HOLDING force command (3,), N, world: touch force to plan over the ramp."""
        n = command.candidate.normal if command.candidate is not None else np.zeros(3)
        touch = state[_S_TOUCH_N] * n
        plan = (np.array(command.force_desired_W, dtype=float)
                if command.mode == HandMode.IN_CONTACT else touch)
        ramp = self._config.force_ramp_s
        s = 1.0 if ramp == 0.0 else minimum_jerk((t - state[_S_SINCE]) / ramp)
        force = touch + s * (plan - touch)
        # The preload: a plan that asks for (almost) nothing would let the hand drift off
        # the surface and strike it again when the plan grows.
        shortfall = self._config.hold_force_n - float(n @ force)
        return force + shortfall * n if shortfall > 0.0 else force

    # ---------------------------------------------------------------- outputs
    def _calc_palm_command(self, context, output) -> None:
        output.set_value(self.palm_command(context))

    def palm_command(self, context) -> HandCommand:
        """The controller's :class:`HandCommand` this instant."""
        state = context.get_discrete_state(self._state).get_value()
        command: HandCommand = self._command_port.Eval(context)
        phase = int(state[_S_PHASE])
        t = context.get_time()
        if phase == HOLDING and command.candidate is not None:
            target = self._holding_target(context, state, command)
            return HandCommand(
                mode=HandMode.IN_CONTACT, target_W=target,
                candidate=command.candidate,
                force_desired_W=self._holding_force(state, command, t),
                candidate_index=command.candidate_index)
        if phase == UNLOADING:
            s = self._unload_progress(state, t)
            return HandCommand(
                mode=HandMode.IN_CONTACT, target_W=np.array(state[_S_GOAL:_S_GOAL + 3]),
                candidate=command.candidate,
                force_desired_W=(1.0 - s) * np.array(state[_S_HELD:_S_HELD + 3]),
                candidate_index=command.candidate_index)
        # FREE with the planner IN_CONTACT (its contact input wired elsewhere) passes
        # the planner's command on; RELEASED never presses again.
        mode = command.mode
        if phase == RELEASED and mode == HandMode.IN_CONTACT:
            mode = HandMode.RELEASING
        if (phase == RELEASED and state[_S_RETRACTING] > 0.5
                and mode in (HandMode.RELEASING, HandMode.IDLE)):
            progress = (t - state[_S_SINCE]) / self._config.retract_s
            if progress < 1.0:
                start = np.array(state[_S_GOAL:_S_GOAL + 3])
                rest = np.array(state[_S_REST:_S_REST + 3])
                return HandCommand(
                    mode=HandMode.RELEASING, target_W=start + minimum_jerk(progress) * (
                        rest - start), candidate=command.candidate, force_desired_W=np.zeros(3),
                    candidate_index=command.candidate_index)
        target = self._palm_goal(command)
        if (phase == FREE and mode == HandMode.REACHING and command.candidate is not None
                and self._config.guard_distance_m > 0.0):
            target = self._guarded(context, command, target)
        force = (np.array(command.force_desired_W, dtype=float) if mode == HandMode.IN_CONTACT
                 else np.zeros(3))
        return HandCommand(mode=mode, target_W=target, candidate=command.candidate,
                           force_desired_W=force, candidate_index=command.candidate_index)

    def _guarded(self, context, command: HandCommand, goal: np.ndarray) -> np.ndarray:
        """The guarded approach's palm target (see the class docstring)."""
        palm = self._palm(context)
        if palm is None:
            return goal
        p, v = palm
        config = self._config
        gap = self.gap(command, p)
        if gap > config.guard_distance_m:
            return goal
        n = command.candidate.normal
        d = float(n @ (p - goal))  # the palm's height above its goal along n
        v_n = float(n @ v)  # > 0 leaving the surface
        v_allow = math.sqrt(config.impact_velocity_mps ** 2
                            + 2.0 * config.guard_deceleration_mps2 * max(gap, 0.0))
        k_v = config.guard_velocity_gain
        # a_n = kp (d_t - d) - kd v_n = -k_v (v_n + v_allow)  =>  d_t below.
        d_t = d + ((self._kd - k_v) * v_n - k_v * v_allow) / self._kp
        return goal + max(d_t, 0.0) * n

    def _calc_filtered(self, context, output) -> None:
        if self._alpha == 1.0:
            measured = np.asarray(self._force_port.Eval(context), dtype=float)
            output.SetFromVector(measured if np.all(np.isfinite(measured)) else np.zeros(3))
            return
        state = context.get_discrete_state(self._state).get_value()
        output.SetFromVector(state[_S_FILTERED:_S_FILTERED + 3])

    def _calc_feedback(self, context, output) -> None:
        measured = np.asarray(self._force_port.Eval(context), dtype=float)
        if self._alpha_fb == 1.0:
            output.SetFromVector(measured)
            return
        state = context.get_discrete_state(self._state).get_value()
        commanded = np.array(self.palm_command(context).force_desired_W, dtype=float)
        output.SetFromVector(state[_S_FB_MEASURED:_S_FB_MEASURED + 3] + commanded
                             - state[_S_FB_COMMAND:_S_FB_COMMAND + 3])

    def _calc_phase_vector(self, context, output) -> None:
        command = self.palm_command(context)
        n = command.candidate.normal if command.candidate is not None else np.zeros(3)
        output.SetFromVector([float(self._phase(context)),
                              float(n @ command.force_desired_W)])
