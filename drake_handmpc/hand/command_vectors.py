"""``HandCommandVectors``: a :class:`~drake_handmpc.hand.command.HandCommand` unpacked into
vectors, for loggers and for consumers that take plain vectors (the whole-body
controller)."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_handmpc.hand.command import HandCommand


class HandCommandVectors(LeafSystem):
    """Unpacks a :class:`~drake_handmpc.hand.command.HandCommand` into vectors, for
    loggers and for consumers that take plain vectors (the whole-body controller).

    .. pydrake_system::

        name: HandCommandVectors
        input_ports:
        - hand_command
        output_ports:
        - hand_mode
        - chosen_contact
        - hand_target
        - hand_force_desired

    Output ports: hand_mode (1,) the :class:`HandMode` value; chosen_contact (1,) the
    command's ``candidate_index`` (-1 when no candidate is chosen), for logs only;
    hand_target (3,) m, world; hand_force_desired (3,) N, world, ON the robot.
    """

    def __init__(self):
        super().__init__()
        self._command_port = self.DeclareAbstractInputPort(
            "hand_command", AbstractValue.Make(HandCommand.idle()))
        ticket = {self._command_port.ticket()}
        self.DeclareVectorOutputPort(
            "hand_mode", BasicVector(1),
            lambda c, o: o.SetAtIndex(0, float(self._command(c).mode)),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "chosen_contact", BasicVector(1),
            lambda c, o: o.SetAtIndex(0, float(self._command(c).candidate_index)),
            prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "hand_target", BasicVector(3),
            lambda c, o: o.SetFromVector(self._command(c).target_W), prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(
            "hand_force_desired", BasicVector(3),
            lambda c, o: o.SetFromVector(self._command(c).force_desired_W),
            prerequisites_of_calc=ticket)

    def get_hand_command_input_port(self):
        return self._command_port

    def _command(self, context) -> HandCommand:
        return self._command_port.Eval(context)
