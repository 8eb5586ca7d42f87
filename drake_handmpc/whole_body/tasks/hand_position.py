"""Hand position task: the palm toward the planner's target, zero target velocity (3 rows).

Active while the hand reaches, releases, or is in contact with the hand force outside
the QP ("feedback" mode); in contact it uses ``contact_kp``.
"""

import dataclasses
import typing

import numpy as np

from drake_handmpc.core.checks import nonnegative, positive
from drake_handmpc.whole_body.tasks.base import GainTask, TaskConfig, pd3

_ZEROS3 = (0.0, 0.0, 0.0)


class HandPositionTask(GainTask):
    """``a_des = kp (p_target - p_palm) - kd v_palm``, m/s^2, world."""

    num_rows = 3

    def __init__(self, name, config: "HandPositionTaskConfig", model):
        super().__init__(name, config)
        self.contact_kp = config.contact_kp
        self._palm = model.frames.palm_frame

    def active(self, refs):
        return refs.hand_tracking

    def fill(self, kin, refs, rows, start):
        stop = start + 3
        kp = self.contact_kp if refs.hand_in_contact else self.kp
        rows.J[start:stop] = kin.J_hand
        rows.jdv[start:stop] = kin.Jdv_hand
        rows.a_des[start:stop] = pd3(
            _ZEROS3, np.asarray(refs.hand_target, dtype=float).tolist(), kin.p_WH.tolist(),
            _ZEROS3, kin.v_WH.tolist(), kp, self.kd)

    def measure(self, plant, plant_context, refs):
        return None, self._palm.CalcPoseInWorld(plant_context).translation()


@dataclasses.dataclass
class HandPositionTaskConfig(TaskConfig):
    """Weight, stiffness (1/s^2) and damping (1/s) of the palm position task.

    ``kd`` is also the damping of the palm's zero-acceleration constraint in the
    "in_qp" hand-force mode.
    """

    task: typing.ClassVar[type] = HandPositionTask

    weight: float = positive(20.0)
    kp: float = nonnegative(150.0)
    kd: float = nonnegative(25.0)
    # Stiffness while in contact ("feedback" mode), 1/s^2. The target of a press lies
    # inside the wall, so any stiffness adds an untracked force; 0 leaves only damping
    # and the force comes from the feedback law alone.
    contact_kp: float = nonnegative(0.0)
