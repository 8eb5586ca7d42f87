"""Pelvis orientation task: the pelvis toward the heading frame (3 angular rows).

With the centroidal shortcut the pelvis' angular Jacobian is a constant selection of
the base rotation velocities and its bias is zero, so the task is fixed (its Gram is
cached by the stack).
"""

import dataclasses

from drake_handmpc.whole_body.checks import nonnegative, positive
from drake_handmpc.whole_body.tasks.base import Task, TaskConfig, orientation3


@dataclasses.dataclass
class PelvisTaskConfig(TaskConfig):
    """Weight, stiffness (1/s^2) and damping (1/s) of the pelvis orientation task."""

    weight: float = positive(20.0)
    kp: float = nonnegative(200.0)
    kd: float = nonnegative(30.0)

    def build(self, name, model):
        return PelvisTask(name, self, model)


class PelvisTask(Task):
    """``a_des = kp e(R_heading, R_WP) - kd w_WP``, rad/s^2, world."""

    num_rows = 3

    def __init__(self, name, config: PelvisTaskConfig, model):
        self.name = name
        self.weight = config.weight
        self.kp, self.kd = config.kp, config.kd
        self._frame = model.frames.pelvis_frame
        self._jacobian = model.frames.pelvis_angular_jacobian
        self.fixed = self._jacobian is not None

    def constant_jacobian(self):
        return self._jacobian

    def fill(self, kin, refs, rows, start):
        stop = start + 3
        if not self.fixed:
            rows.J[start:stop] = kin.J_pelvis
        rows.jdv[start:stop] = kin.Jdv_pelvis  # zero with the shortcut
        rows.a_des[start:stop] = orientation3(kin.R_WP, kin.w_WP.tolist(), refs.R_heading,
                                              self.kp, self.kd)

    def measure(self, plant, plant_context, refs):
        return self._frame.CalcRotationMatrixInWorld(plant_context).matrix(), None
