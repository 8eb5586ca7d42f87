"""Torso orientation task: the torso toward the heading frame (3 angular rows)."""

import dataclasses
import typing

from drake_handmpc.core.checks import nonnegative, positive
from drake_handmpc.whole_body.tasks.base import FrameOrientationTask, TaskConfig


class TorsoTask(FrameOrientationTask):
    """``a_des = kp e(R_heading, R_WT) - kd w_WT``, rad/s^2, world."""

    def __init__(self, name, config: "TorsoTaskConfig", model):
        super().__init__(name, config, model.frames.torso_frame, "torso", "T")


@dataclasses.dataclass
class TorsoTaskConfig(TaskConfig):
    """Weight, stiffness (1/s^2) and damping (1/s) of the torso orientation task.

    The weight was 10: on the shipped demo, after the hand struck the wall, the task's
    demand for torso angular acceleration (the feet could not give it) was met by the
    reaction of the free arm, flung over the head (2.69 rad at the shoulder). At 1, with
    the free-arm task holding that arm, the demo touches once instead of 5 times, its
    peak hand force is 122.5 N instead of 190.7 N, and the 10 s walk in place tracks its
    CoM as before (RMS 0.40 mm); at 2 it touched 6 times in 3 contacts, at 3 14 times in
    2. The cost: on the 3.5 s low-friction case the hand slips (over 1 mm/s) on 11.5 %
    of its contact samples instead of 2.9 %.
    """

    task: typing.ClassVar[type] = TorsoTask

    weight: float = positive(1.0)
    kp: float = nonnegative(200.0)
    kd: float = nonnegative(30.0)
