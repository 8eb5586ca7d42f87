"""The hand contact phase: between the hand planner and the whole-body controller.

The hand contact planner reasons about surface points and planned forces at its own
tick; the whole-body controller moves the palm (the hand sphere's centre) at 1 kHz.
:class:`HandContactPhase` turns the planner's command into the controller's: the palm
target one hand radius (minus a press depth) out of the surface.

:class:`HandCommandFromVectors` packs a commander's plain vectors (mode, palm target,
desired force) and a fixed candidate into the controller's
:class:`~drake_handmpc.hand_command.HandCommand`.

Sign convention: forces are the force ON the robot at the hand, world frame, N.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_handmpc.contacts import ContactCandidate
from drake_handmpc.errors import ConfigError
from drake_handmpc.hand_command import HandCommand, HandMode
from drake_handmpc.validation import require_nonnegative, require_positive

_HAND_MODES = {int(mode): mode for mode in HandMode}


class HandContactPhase(LeafSystem):
    """The controller's palm command from the planner's surface command.

    .. pydrake_system::

        name: HandContactPhase
        input_ports:
        - hand_command
        output_ports:
        - palm_command

    Input ``hand_command``: the planner's :class:`HandCommand` (its target a surface
    point, its candidate the surface). Output ``palm_command``: the same mode, force and
    candidate with the target moved out to the palm, ``target + (hand_radius_m -
    press_depth_m) n`` (a target exactly at the surface stops the hand just short of
    touching).

    Args:
        hand_radius_m: palm to contact surface, m (> 0).
        press_depth_m: how far past the surface the palm target lies, m, in
            [0, hand_radius_m).
    """

    def __init__(self, hand_radius_m: float, press_depth_m: float = 0.0):
        super().__init__()
        self._radius = require_positive("hand_radius_m", hand_radius_m)
        self._press = require_nonnegative("press_depth_m", press_depth_m)
        if self._press >= self._radius:
            raise ConfigError(f"press_depth_m={press_depth_m!r} must be < hand_radius_m="
                              f"{hand_radius_m!r}")
        self._command_port = self.DeclareAbstractInputPort(
            "hand_command", AbstractValue.Make(HandCommand.idle()))
        self._palm_port = self.DeclareAbstractOutputPort(
            "palm_command", lambda: AbstractValue.Make(HandCommand.idle()),
            self._calc_palm_command, prerequisites_of_calc={self._command_port.ticket()})

    def get_hand_command_input_port(self):
        return self._command_port

    def get_palm_command_output_port(self):
        return self._palm_port

    def _calc_palm_command(self, context, output) -> None:
        command: HandCommand = self._command_port.Eval(context)
        target = np.array(command.target_W, dtype=float)
        if command.candidate is not None:
            target = target + (self._radius - self._press) * command.candidate.normal
        output.set_value(HandCommand(
            mode=command.mode, target_W=target, candidate=command.candidate,
            force_desired_W=np.array(command.force_desired_W, dtype=float),
            candidate_index=command.candidate_index))


class HandCommandFromVectors(LeafSystem):
    """Packs ``hand_mode`` (1), ``hand_target`` (3, palm, m, world) and
    ``hand_force_desired`` (3, N, world, ON the robot) into a :class:`HandCommand` on
    ``hand_command``; outside IDLE it carries ``candidate`` (the surface the commander
    presses on, whose normal the controller's "in_qp" mode uses).

    .. pydrake_system::

        name: HandCommandFromVectors
        input_ports:
        - hand_mode
        - hand_target
        - hand_force_desired
        output_ports:
        - hand_command
    """

    def __init__(self, candidate: ContactCandidate | None = None):
        super().__init__()
        if candidate is not None and not isinstance(candidate, ContactCandidate):
            raise ConfigError(f"candidate={candidate!r} must be a ContactCandidate or None")
        self._candidate = candidate
        self._mode = self.DeclareVectorInputPort("hand_mode", 1)
        self._target = self.DeclareVectorInputPort("hand_target", 3)
        self._force = self.DeclareVectorInputPort("hand_force_desired", 3)
        self.DeclareAbstractOutputPort(
            "hand_command", lambda: AbstractValue.Make(HandCommand.idle()), self._calc,
            prerequisites_of_calc={self._mode.ticket(), self._target.ticket(),
                                   self._force.ticket()})

    def _calc(self, context, output) -> None:
        value = float(self._mode.Eval(context)[0])
        mode = _HAND_MODES.get(int(round(value)), HandMode.IDLE) if np.isfinite(value) \
            else HandMode.IDLE
        target = np.array(self._target.Eval(context), dtype=float)
        if mode == HandMode.IDLE:
            output.set_value(HandCommand.idle(target))
            return
        output.set_value(HandCommand(
            mode=mode, target_W=target, candidate=self._candidate,
            force_desired_W=np.array(self._force.Eval(context), dtype=float),
            candidate_index=-1 if self._candidate is None else 0))
