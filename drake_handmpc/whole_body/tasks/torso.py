"""Torso orientation task: the torso toward the heading frame (3 angular rows)."""

import dataclasses

from drake_handmpc.whole_body.checks import nonnegative, positive
from drake_handmpc.whole_body.tasks.base import Task, TaskConfig, orientation3


@dataclasses.dataclass
class TorsoTaskConfig(TaskConfig):
    """Weight, stiffness (1/s^2) and damping (1/s) of the torso orientation task."""

    weight: float = positive(10.0)
    kp: float = nonnegative(200.0)
    kd: float = nonnegative(30.0)

    def build(self, name, model):
        return TorsoTask(name, self, model)


class TorsoTask(Task):
    """``a_des = kp e(R_heading, R_WT) - kd w_WT``, rad/s^2, world."""

    num_rows = 3

    def __init__(self, name, config: TorsoTaskConfig, model):
        self.name = name
        self.weight = config.weight
        self.kp, self.kd = config.kp, config.kd
        self._frame = model.frames.torso_frame

    def fill(self, kin, refs, rows, start):
        stop = start + 3
        rows.J[start:stop] = kin.J_torso
        rows.jdv[start:stop] = kin.Jdv_torso
        rows.a_des[start:stop] = orientation3(kin.R_WT, kin.w_WT.tolist(), refs.R_heading,
                                              self.kp, self.kd)

    def measure(self, plant, plant_context, refs):
        return self._frame.CalcRotationMatrixInWorld(plant_context).matrix(), None
