"""The ``reach`` task's scripted hand: :class:`ReachCommander` gives its hand mode, target
and desired force."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.scratch import declare_plant_context_scratch
from drake_handmpc.core.validation import (
    require_finite_array,
    require_nonnegative,
    require_positive,
)
from drake_handmpc.hand.palm import is_touch, palm_goal, surface_gap

CONTACT_DISTANCE_M = 0.02
"""Palm gap to the surface (m) below which a sensed force means contact for the reach
commander: sensor bias or noise alone is not contact."""


def minimum_jerk(s: float) -> float:
    """The minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of s clipped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


# ReachCommander state layout: [mode, mode_start_s, p0_x, p0_y, p0_z].
_R_MODE, _R_START, _R_P0 = 0, 1, 2


class ReachCommander(LeafSystem):
    """The ``reach`` task: idle, reach a wall point, press with a force, release, idle.

    Modes (``hand_mode`` values, as the whole-body controller reads them): 0 idle until
    ``start_s``; 1 reaching: the palm target moves from where the palm was along a
    minimum-jerk path to ``p_WC + (hand_radius - press_depth) n`` over ``approach_s``
    and stays there; 2 in contact, entered when the measured force along n exceeds
    ``contact_threshold_n``: the desired force ON the robot ramps to ``force_n n`` over
    ``force_ramp_s`` (contact also needs the palm within ``CONTACT_DISTANCE_M`` of the
    surface, so sensor bias or noise alone does not trigger it); 3 releasing after
    ``hold_s`` in contact (never if 0): force zero, target backs off 0.1 m along n over
    ``approach_s``, then idle.

    .. pydrake_system::

        name: ReachCommander
        input_ports:
        - robot_state
        - hand_force_measured
        output_ports:
        - hand_mode
        - hand_target
        - hand_force_desired
        - hand_contact_normal

    Args:
        plant: the MultibodyPlant (for the palm position at reach start).
        palm_frame: the frame whose origin is the palm (hand sphere centre).
        p_WC: (3,) the contact point on the wall, in meters, world.
        normal_W: (3,) the surface's outward normal (toward the robot), normalized here.
        hand_radius_m, press_depth_m, force_n, start_s, approach_s, force_ramp_s,
        contact_threshold_n, hold_s: as in ``scenario.ReachConfig`` (m, N, s).
        period_s: update period, in seconds (the controller's).
    """

    BACK_OFF_M = 0.1
    def __init__(self, plant, palm_frame, p_WC, normal_W, *, hand_radius_m: float,
                 press_depth_m: float, force_n: float, start_s: float, approach_s: float,
                 force_ramp_s: float, contact_threshold_n: float, hold_s: float,
                 period_s: float = 0.001):
        super().__init__()
        self._plant = plant
        self._palm_frame = palm_frame
        self._p_WC = require_finite_array("p_WC", p_WC, (3,)).copy()
        normal = require_finite_array("normal_W", normal_W, (3,))
        if np.linalg.norm(normal) < 1e-9:
            raise ConfigError(f"normal_W={normal_W!r} must be non-zero")
        self._n = normal / np.linalg.norm(normal)
        self._radius = require_positive("hand_radius_m", hand_radius_m)
        self._press = require_nonnegative("press_depth_m", press_depth_m)
        self._force = require_nonnegative("force_n", force_n)
        self._start = require_nonnegative("start_s", start_s)
        self._approach = require_positive("approach_s", approach_s)
        self._ramp = require_nonnegative("force_ramp_s", force_ramp_s)
        self._threshold = require_positive("contact_threshold_n", contact_threshold_n)
        self._hold = require_nonnegative("hold_s", hold_s)
        self._period = require_positive("period_s", period_s)
        self._p_goal = palm_goal(self._p_WC, self._n, self._radius, self._press)

        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("robot_state", nx)
        self._force_port = self.DeclareVectorInputPort("hand_force_measured", 3)
        self._state = self.DeclareDiscreteState(5)
        self._scratch = declare_plant_context_scratch(self, plant)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        depends = {self.time_ticket(), self.discrete_state_ticket(self._state)}
        self._mode_port = self.DeclareVectorOutputPort(
            "hand_mode", 1, self._calc_mode,
            prerequisites_of_calc={self.discrete_state_ticket(self._state)},
        )
        self._target_port = self.DeclareVectorOutputPort(
            "hand_target", 3, self._calc_target, prerequisites_of_calc=depends
        )
        self._force_desired_port = self.DeclareVectorOutputPort(
            "hand_force_desired", 3, self._calc_force, prerequisites_of_calc=depends
        )
        self._normal_port = self.DeclareVectorOutputPort(
            "hand_contact_normal", 3, lambda context, out: out.SetFromVector(self._n),
            prerequisites_of_calc={self.nothing_ticket()},
        )

    @property
    def goal_W(self) -> np.ndarray:
        """The palm target (3,) while in contact, in meters, world."""
        return self._p_goal.copy()

    @property
    def normal_W(self) -> np.ndarray:
        return self._n.copy()

    def surface_gap(self, p_WPalm) -> float:
        """Distance from the hand sphere to the contact plane, in meters (< 0: pressed in)."""
        return surface_gap(p_WPalm, self._p_WC, self._n, self._radius)

    def get_robot_state_input_port(self):
        return self._state_port

    def get_hand_force_measured_input_port(self):
        return self._force_port

    def get_hand_mode_output_port(self):
        return self._mode_port

    def get_hand_target_output_port(self):
        return self._target_port

    def get_hand_force_desired_output_port(self):
        return self._force_desired_port

    def get_hand_contact_normal_output_port(self):
        return self._normal_port

    def _palm_position(self, context) -> np.ndarray | None:
        x = self._state_port.Eval(context)
        if not np.all(np.isfinite(x)):
            return None
        scratch = self._scratch.get_mutable_cache_entry_value(context)
        plant_context = scratch.GetMutableValueOrThrow()
        self._plant.SetPositionsAndVelocities(plant_context, x)
        return self._palm_frame.CalcPoseInWorld(plant_context).translation().copy()

    def _update(self, context, discrete_state):
        state = context.get_discrete_state(self._state).get_value().copy()
        t = context.get_time()
        mode = int(round(state[_R_MODE]))
        if mode == 0 and state[_R_START] == 0.0 and t >= self._start:
            palm = self._palm_position(context)
            if palm is not None:
                state[_R_MODE], state[_R_START], state[_R_P0:] = 1, t, palm
        elif mode == 1:
            measured = np.asarray(self._force_port.Eval(context))
            f_n = float(measured @ self._n) if np.all(np.isfinite(measured)) else -math.inf
            palm = self._palm_position(context) if f_n >= self._threshold else None
            if palm is not None and is_touch(f_n, self.surface_gap(palm), self._threshold,
                                             CONTACT_DISTANCE_M):
                state[_R_MODE], state[_R_START] = 2, t
        elif mode == 2 and self._hold > 0.0 and t - state[_R_START] >= self._hold:
            state[_R_MODE], state[_R_START] = 3, t
        elif mode == 3 and t - state[_R_START] >= self._approach:
            # Idle for good: a negative start marks "done" so the reach does not restart.
            state[_R_MODE], state[_R_START] = 0, -1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(state)

    def _calc_mode(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(self._state).get_value()[_R_MODE])

    def _calc_target(self, context, output):
        state = context.get_discrete_state(self._state).get_value()
        mode = int(round(state[_R_MODE]))
        t = context.get_time()
        if mode == 1:
            s = minimum_jerk((t - state[_R_START]) / self._approach)
            target = state[_R_P0:] + s * (self._p_goal - state[_R_P0:])
        elif mode == 3:
            s = minimum_jerk((t - state[_R_START]) / self._approach)
            target = self._p_goal + s * self.BACK_OFF_M * self._n
        elif mode == 2:
            target = self._p_goal
        else:
            target = self._p_goal + self.BACK_OFF_M * self._n if state[_R_START] < 0 else (
                state[_R_P0:] if np.any(state[_R_P0:]) else self._p_goal)
        output.SetFromVector(target)

    def _calc_force(self, context, output):
        state = context.get_discrete_state(self._state).get_value()
        if int(round(state[_R_MODE])) != 2:
            output.SetFromVector(np.zeros(3))
            return
        elapsed = context.get_time() - state[_R_START]
        ramp = 1.0 if self._ramp == 0.0 else min(max(elapsed / self._ramp, 0.0), 1.0)
        output.SetFromVector(ramp * self._force * self._n)
