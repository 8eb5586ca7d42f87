"""The ``reach`` task's scripted hand: :class:`ReachCommander`, a hand planner that
sends one candidate's :class:`~drake_handmpc.hand.command.HandCommand` on a timetable.

The contact itself (the palm target of the surface point, the touch, the force ramp,
the unloading release) is the hand contact phase's, as for the hand contact planner
(:class:`~drake_handmpc.hand.contact_phase.HandContactPhase`)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_handmpc.core.contacts import ContactCandidate
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_nonnegative, require_positive
from drake_handmpc.hand.command import HandCommand, HandMode
from drake_handmpc.hand.palm import palm_goal, surface_point_of_palm


def minimum_jerk(s: float) -> float:
    """The minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of s clipped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


# ReachCommander state layout: [mode, mode_start_s, s0_x, s0_y, s0_z] (s0: the surface
# point of the palm where the reach began).
_R_MODE, _R_START, _R_S0 = 0, 1, 2


class ReachCommander(LeafSystem):
    """The ``reach`` task: idle, reach a candidate, press with a force, release, idle.

    Its ``hand_command`` (the hand planner's message, in surface points) goes through
    the hand contact phase to the controller. Modes: IDLE until ``start_s``; REACHING:
    the palm goal of the target moves from where the palm was along a minimum-jerk path
    to the candidate's over ``approach_s`` and stays there; IN_CONTACT once the contact
    phase reports the touch (its ``hand_contact``): the desired force ON the robot is
    ``force_n`` along the normal (the contact phase ramps it from the touch force);
    RELEASING after ``hold_s`` in contact (never if 0): no force, the target backs off
    ``BACK_OFF_M`` along the normal over ``approach_s``; then IDLE for good.

    .. pydrake_system::

        name: ReachCommander
        input_ports:
        - hand_position
        - hand_contact
        output_ports:
        - hand_command

    Args:
        candidate: the ContactCandidate reached (its point, normal, friction, limit).
        hand_radius_m, press_depth_m: the palm's offset from the surface point (m), as
            the contact phase takes them: the palm path is planned in palm points.
        force_n, start_s, approach_s, hold_s: the reach's timetable (N, s).
        period_s: update period, in seconds (the controller's).
    """

    BACK_OFF_M = 0.1

    def __init__(self, candidate: ContactCandidate, *, hand_radius_m: float,
                 press_depth_m: float, force_n: float, start_s: float, approach_s: float,
                 hold_s: float, period_s: float = 0.001):
        super().__init__()
        if not isinstance(candidate, ContactCandidate):
            raise ConfigError(f"candidate={candidate!r} must be a ContactCandidate")
        self._candidate = candidate
        self._p_WC = np.array(candidate.position, dtype=float)
        self._n = np.array(candidate.normal, dtype=float)
        self._radius = require_positive("hand_radius_m", hand_radius_m)
        self._press = require_nonnegative("press_depth_m", press_depth_m)
        self._force = require_nonnegative("force_n", force_n)
        self._start = require_nonnegative("start_s", start_s)
        self._approach = require_positive("approach_s", approach_s)
        self._hold = require_nonnegative("hold_s", hold_s)
        self._period = require_positive("period_s", period_s)
        self._p_goal = palm_goal(self._p_WC, self._n, self._radius, self._press)

        self._palm_port = self.DeclareVectorInputPort("hand_position", 3)
        self._contact_port = self.DeclareVectorInputPort("hand_contact", 1)
        self._state = self.DeclareDiscreteState(5)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self._command_port = self.DeclareAbstractOutputPort(
            "hand_command", lambda: AbstractValue.Make(HandCommand.idle()), self._calc,
            prerequisites_of_calc={self.time_ticket(), self.discrete_state_ticket(self._state)})

    @property
    def goal_W(self) -> np.ndarray:
        """The palm goal (3,) of the candidate, in meters, world."""
        return self._p_goal.copy()

    @property
    def normal_W(self) -> np.ndarray:
        return self._n.copy()

    def get_hand_position_input_port(self):
        return self._palm_port

    def get_hand_contact_input_port(self):
        return self._contact_port

    def get_hand_command_output_port(self):
        return self._command_port

    def _update(self, context, discrete_state):
        state = context.get_discrete_state(self._state).get_value().copy()
        t = context.get_time()
        mode = int(round(state[_R_MODE]))
        if mode == HandMode.IDLE and state[_R_START] == 0.0 and t >= self._start:
            palm = np.asarray(self._palm_port.Eval(context), dtype=float)
            if np.all(np.isfinite(palm)):
                state[_R_MODE], state[_R_START] = HandMode.REACHING, t
                state[_R_S0:] = surface_point_of_palm(palm, self._n, self._radius, self._press)
        elif mode == HandMode.REACHING and self._contact_port.Eval(context)[0] > 0.5:
            state[_R_MODE], state[_R_START] = HandMode.IN_CONTACT, t
        elif (mode == HandMode.IN_CONTACT and self._hold > 0.0
              and t - state[_R_START] >= self._hold):
            state[_R_MODE], state[_R_START] = HandMode.RELEASING, t
        elif mode == HandMode.RELEASING and t - state[_R_START] >= self._approach:
            # Idle for good: a negative start marks "done" so the reach does not restart.
            state[_R_MODE], state[_R_START] = HandMode.IDLE, -1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(state)

    def _calc(self, context, output):
        state = context.get_discrete_state(self._state).get_value()
        mode = HandMode(int(round(state[_R_MODE])))
        t = context.get_time()
        force = np.zeros(3)
        if mode == HandMode.REACHING:
            s = minimum_jerk((t - state[_R_START]) / self._approach)
            target = state[_R_S0:] + s * (self._p_WC - state[_R_S0:])
        elif mode == HandMode.IN_CONTACT:
            target, force = self._p_WC.copy(), self._force * self._n
        elif mode == HandMode.RELEASING:
            s = minimum_jerk((t - state[_R_START]) / self._approach)
            target = self._p_WC + s * self.BACK_OFF_M * self._n
        else:
            done = state[_R_START] < 0.0
            output.set_value(HandCommand.idle(
                self._p_goal + self.BACK_OFF_M * self._n if done else self._p_goal))
            return
        output.set_value(HandCommand(mode=mode, target_W=target, candidate=self._candidate,
                                     force_desired_W=force, candidate_index=0))
