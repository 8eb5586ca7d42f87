"""The hand's modes and the one message the hand contact planner sends.

:class:`HandMode` is the paper's Algorithm-1 mode machine (idle, reaching, in
contact, releasing); its integer value is what the logged ``hand_mode`` signal
and the whole-body controller's ``hand_mode`` input carry.

:class:`HandCommand` is what ``HandContactPlannerSystem`` puts on its
``hand_command`` output: the mode, the target point, the chosen
:class:`~drake_handmpc.core.contacts.ContactCandidate` itself (no index into a list
that consumers would have to hold a copy of) and the desired force.

Sign convention: the desired force is the force ON the robot at the hand, world
frame, in newtons.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.core.contacts import ContactCandidate


class HandMode(enum.IntEnum):
    """Algorithm 1's hand modes; the integer value is the logged ``hand_mode``."""

    IDLE = 0
    REACHING = 1
    IN_CONTACT = 2
    RELEASING = 3


def _zeros3() -> np.ndarray:
    return np.zeros(3)


@dataclass(frozen=True)
class HandCommand:
    """One tick of the hand planner's output (treat the arrays as read-only).

    Attributes:
        mode: the :class:`HandMode`.
        target_W: (3,) hand target point, m, world: the chosen candidate's surface
            point while reaching or in contact, the rest point otherwise.
        candidate: the chosen :class:`ContactCandidate`, or None when none is chosen
            (always None in IDLE).
        force_desired_W: (3,) desired force ON the robot at the hand, N, world (zero
            outside IN_CONTACT).
        candidate_index: the candidate's position in the planner's candidate list,
            -1 when ``candidate`` is None; only for logs and summaries, which name
            the chosen contact by it.
    """

    mode: HandMode = HandMode.IDLE
    target_W: np.ndarray = field(default_factory=_zeros3)
    candidate: ContactCandidate | None = None
    force_desired_W: np.ndarray = field(default_factory=_zeros3)
    candidate_index: int = -1

    def __deepcopy__(self, memo) -> HandCommand:
        """Copies the arrays and shares the candidate: a ContactCandidate is immutable,
        so sharing it is safe and spares a copy of its arrays on every clone. Drake
        copies a value this way when a port value is fixed or cloned."""
        return HandCommand(mode=self.mode, target_W=np.array(self.target_W, dtype=float),
                           candidate=self.candidate,
                           force_desired_W=np.array(self.force_desired_W, dtype=float),
                           candidate_index=int(self.candidate_index))

    @classmethod
    def idle(cls, target_W=None) -> HandCommand:
        """IDLE, no candidate, zero force; the target is ``target_W`` (m, world) or 0."""
        target = np.zeros(3) if target_W is None else np.array(target_W, dtype=float)
        return cls(mode=HandMode.IDLE, target_W=target)
