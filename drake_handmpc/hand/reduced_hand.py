"""``ReducedHand``: the hand and the wall of the reduced model, for fast experiments.

The reduced (LIPM) plant has no arm. This system stands in for the arm and the
wall physics of the whole-body simulation with a deliberately simple, stated
model:

- The hand point moves toward its target (the ``target_W`` of the planner's hand command) at
  ``hand_speed`` m/s along a straight line; with no chosen contact the target is
  the rest point the planner sends. The arm cannot stretch beyond ``arm_length`` from
  the shoulder: a target further away is never reached.
- Contact is made once the hand has been within ``contact_tolerance`` of the chosen
  candidate's point for ``reach_delay`` s (the final approach: the humanoid's palm
  crosses most of the distance fast and its last centimetres slowly), so the touch
  comes when the planner's reach-time model says (``distance / hand_speed +
  reach_delay``, from the hand's current point at every tick, as the planner
  computes N_D); it stays at that point while in contact and breaks when the
  shoulder moves further than ``arm_length`` from it or the planner leaves
  IN_CONTACT.
- The force on the robot follows the planner's desired force through a first-
  order lag of ``force_time_constant`` s (imperfect force tracking) and is then
  limited to what the surface can give: normal component in
  ``[0, max_normal_force]``, tangential components within ``mu`` times the
  normal (a linearized cone, like the planner's). Each tick that had to limit
  the force counts as a slip.

Units: m, s, N; world frame.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_handmpc.core.contacts import ContactCandidate
from drake_handmpc.core.validation import (
    require_finite_array,
    require_nonnegative,
    require_positive,
)
from drake_handmpc.hand.command import HandCommand, HandMode

# Discrete state layout.
_P = slice(0, 3)  # hand point, m
_F = slice(3, 6)  # force on the robot, N
_CONTACT = 6  # 1.0 while in contact
_SLIPS = 7  # ticks on which the surface limited the force
_WAITED = 8  # s the hand has been at its chosen point before the touch
_STATE_SIZE = 9


class ReducedHand(LeafSystem):
    """Kinematic hand plus a rigid wall with linearized friction, for the LIPM plant.

    .. pydrake_system::

        name: ReducedHand
        input_ports:
        - hand_command
        - shoulder_position
        output_ports:
        - hand_position
        - hand_contact
        - hand_force
        - slip_count

    Input ports: hand_command, the planner's
    :class:`~drake_handmpc.hand.command.HandCommand` (its candidate is the surface the
    hand goes to); shoulder_position (3,) m, world.

    Args:
        initial_hand_position: (3,) m.
        hand_speed: m/s (> 0). arm_length: m (> 0).
        reach_delay: s the hand stays at the chosen point before the touch (>= 0).
        contact_tolerance: m (> 0). force_time_constant: s (>= 0; 0 = perfect tracking).
        period_s: update period, s.
    """

    def __init__(self, initial_hand_position, *, hand_speed: float,
                 reach_delay: float, arm_length: float = 0.75,
                 contact_tolerance: float = 0.01, force_time_constant: float = 0.02,
                 period_s: float = 0.001):
        super().__init__()
        self._speed = require_positive("hand_speed", hand_speed)
        self._reach_delay = require_nonnegative("reach_delay", reach_delay)
        self._arm = require_positive("arm_length", arm_length)
        self._tolerance = require_positive("contact_tolerance", contact_tolerance)
        self._tau = require_nonnegative("force_time_constant", force_time_constant)
        self._period = require_positive("period_s", period_s)
        initial = np.zeros(_STATE_SIZE)
        initial[_P] = require_finite_array("initial_hand_position", initial_hand_position, (3,))
        self._command_port = self.DeclareAbstractInputPort(
            "hand_command", AbstractValue.Make(HandCommand.idle()))
        self._shoulder_port = self.DeclareVectorInputPort("shoulder_position", 3)
        self._state_index = self.DeclareDiscreteState(initial)
        # The force lag's factor per update (first-order hold of 1 - exp(-T / tau)).
        self._alpha = 1.0 if self._tau == 0.0 else float(1.0 - np.exp(-self._period / self._tau))
        self._surfaces: dict[int, tuple] = {}
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        # Each output port reads one slice of the discrete state.
        ticket = {self.discrete_state_ticket(self._state_index)}
        self._position_out, self._contact_out, self._force_out, self._slip_out = (
            self.DeclareVectorOutputPort(
                name, BasicVector(size),
                lambda c, o, part=part: o.SetFromVector(self._x(c)[part]),
                prerequisites_of_calc=ticket)
            for name, size, part in (
                ("hand_position", 3, _P), ("hand_contact", 1, slice(_CONTACT, _CONTACT + 1)),
                ("hand_force", 3, _F), ("slip_count", 1, slice(_SLIPS, _SLIPS + 1))))

    def get_hand_command_input_port(self):
        return self._command_port

    def get_shoulder_position_input_port(self):
        return self._shoulder_port

    def get_hand_position_output_port(self):
        return self._position_out

    def get_hand_contact_output_port(self):
        return self._contact_out

    def get_hand_force_output_port(self):
        return self._force_out

    def get_slip_count_output_port(self):
        return self._slip_out

    def _x(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state_index).get_value()

    def _surface(self, candidate: ContactCandidate) -> tuple:
        """The candidate as floats (position, rows of R_WS, mu, max normal force)."""
        found = self._surfaces.get(id(candidate))
        if found is None or found[0] is not candidate:
            if len(self._surfaces) >= 64:
                self._surfaces.clear()
            found = self._surfaces[id(candidate)] = (
                candidate, tuple(candidate.position.tolist()),
                tuple(tuple(row) for row in candidate.rotation.tolist()),
                float(candidate.mu), float(candidate.max_normal_force))
        return found

    def _update(self, context, discrete_state):
        # Python floats throughout: this runs every 1 ms, on 3-vectors.
        x = self._x(context).tolist()
        command: HandCommand = self._command_port.Eval(context)
        mode = command.mode
        target = _floats(command.target_W)
        desired = _floats(command.force_desired_W)
        sx, sy, sz = self._shoulder_port.Eval(context).tolist()
        if not (all(math.isfinite(v) for v in target) and all(math.isfinite(v) for v in desired)
                and math.isfinite(sx) and math.isfinite(sy) and math.isfinite(sz)):
            target, desired = x[0:3], [0.0, 0.0, 0.0]
        hx, hy, hz = x[0:3]
        candidate = command.candidate
        in_contact = x[_CONTACT] > 0.5
        wants_contact = candidate is not None and mode in (HandMode.REACHING, HandMode.IN_CONTACT)
        surface = self._surface(candidate) if candidate is not None else None
        if in_contact and (not wants_contact
                           or _norm(surface[1][0] - sx, surface[1][1] - sy,
                                    surface[1][2] - sz) > self._arm):
            in_contact = False
        waited = 0.0
        if in_contact:
            hx, hy, hz = surface[1]
        else:
            gx, gy, gz = surface[1] if wants_contact else target
            # The arm cannot stretch: the goal is clipped to the reachable sphere.
            ox, oy, oz = gx - sx, gy - sy, gz - sz
            distance = _norm(ox, oy, oz)
            if distance > self._arm:
                scale = self._arm / distance
                gx, gy, gz = sx + ox * scale, sy + oy * scale, sz + oz * scale
            dx, dy, dz = gx - hx, gy - hy, gz - hz
            length = _norm(dx, dy, dz)
            max_step = self._speed * self._period
            if length <= max_step:
                hx, hy, hz = gx, gy, gz
            else:
                scale = max_step / length
                hx, hy, hz = hx + dx * scale, hy + dy * scale, hz + dz * scale
            if wants_contact:
                px, py, pz = surface[1]
                if _norm(hx - px, hy - py, hz - pz) <= self._tolerance:
                    hx, hy, hz = px, py, pz
                    waited = x[_WAITED] + self._period
                    if waited >= self._reach_delay - 1e-9:
                        in_contact = True
        force = [0.0, 0.0, 0.0]
        slipped = False
        if in_contact and mode == HandMode.IN_CONTACT:
            alpha = self._alpha
            tracked = [x[3 + i] + alpha * (desired[i] - x[3 + i]) for i in range(3)]
            force, slipped = _limit_floats(surface, tracked)
        x[0:3] = [hx, hy, hz]
        x[3:6] = force
        x[_CONTACT] = 1.0 if in_contact else 0.0
        x[_SLIPS] += 1.0 if slipped else 0.0
        x[_WAITED] = waited
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(x)


def _floats(vector) -> list:
    return vector.tolist() if isinstance(vector, np.ndarray) else [float(v) for v in vector]


def _norm(x: float, y: float, z: float) -> float:
    return math.sqrt(x * x + y * y + z * z)


def _limit_floats(surface: tuple, force_W) -> tuple[list, bool]:
    """``force_W`` (N, world) limited to the candidate's surface, on floats (the candidate
    from ``ReducedHand._surface``): in the surface frame the normal component clipped to
    [0, max normal force], each tangential one to mu times it; returns (the limited force
    in world, whether anything was cut by more than 1e-6 N)."""
    _, _, rows, mu, max_normal = surface
    fx, fy, fz = force_W
    # R_WS^T f: the columns of R_WS (b, t, n) dotted with f.
    local = [rows[0][j] * fx + rows[1][j] * fy + rows[2][j] * fz for j in range(3)]
    normal = min(max(local[2], 0.0), max_normal)
    bound = mu * normal
    limited = [min(max(local[0], -bound), bound), min(max(local[1], -bound), bound), normal]
    cut = max(abs(limited[j] - local[j]) for j in range(3)) > 1e-6
    return [row[0] * limited[0] + row[1] * limited[1] + row[2] * limited[2]
            for row in rows], cut


def _limit_to_surface(candidate: ContactCandidate, force_W) -> tuple[np.ndarray, bool]:
    """The part of ``force_W`` the surface can give; True if anything was cut."""
    surface = candidate.rotation.T @ force_W
    limited = surface.copy()
    limited[2] = np.clip(limited[2], 0.0, candidate.max_normal_force)
    bound = candidate.mu * limited[2]
    limited[:2] = np.clip(limited[:2], -bound, bound)
    cut = bool(np.max(np.abs(limited - surface)) > 1e-6)
    return candidate.rotation @ limited, cut
