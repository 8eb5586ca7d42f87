"""Pelvis orientation task: the pelvis toward the heading frame (3 angular rows).

With the centroidal shortcut the pelvis' angular Jacobian is a constant selection of
the base rotation velocities and its bias is zero, so the task is fixed (its Gram is
cached by the stack).
"""

import dataclasses
import typing

from drake_handmpc.core.checks import nonnegative, positive
from drake_handmpc.whole_body.tasks.base import FrameOrientationTask, TaskConfig


class PelvisTask(FrameOrientationTask):
    """``a_des = kp e(R_heading, R_WP) - kd w_WP``, rad/s^2, world."""

    def __init__(self, name, config: "PelvisTaskConfig", model):
        super().__init__(name, config, model.frames.pelvis_frame, "pelvis", "P",
                         model.frames.pelvis_angular_jacobian)


@dataclasses.dataclass
class PelvisTaskConfig(TaskConfig):
    """Weight, stiffness (1/s^2) and damping (1/s) of the pelvis orientation task."""

    task: typing.ClassVar[type] = PelvisTask

    weight: float = positive(20.0)
    kp: float = nonnegative(200.0)
    kd: float = nonnegative(30.0)
