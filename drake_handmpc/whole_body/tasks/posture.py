"""Posture task: every actuated joint toward its nominal angle (one row per actuator).

Its rows select the actuated velocities, so J and the weight are constant: the task is
fixed and the stack caches its Gram matrix.
"""

import dataclasses
import typing

from drake_handmpc.core.checks import nonnegative
from drake_handmpc.whole_body.tasks.base import GainTask, TaskConfig


class JointPostureTask(GainTask):
    """``a_des = kp (q_target - q) - kd v`` of chosen joint coordinates, rad/s^2: the rows
    of a posture-like task (posture, free arm). ``jacobian`` selects the joints' velocity
    columns; ``q_index`` / ``v_index`` are their position and velocity indices."""

    fixed = True

    def __init__(self, name, config, jacobian, q_index, v_index, q_target):
        super().__init__(name, config)
        self._J = jacobian
        self.num_rows = self._J.shape[0]
        self._q_index = q_index
        self._v_index = v_index
        self._q_target = q_target

    def constant_jacobian(self):
        return self._J

    def fill(self, kin, refs, rows, start):
        # Jdot v of a joint coordinate is zero: the jdv rows stay zero.
        rows.a_des[start:start + self.num_rows] = (
            self.kp * (self._q_target - kin.q[self._q_index])
            - self.kd * kin.v[self._v_index])

    def measure(self, plant, plant_context, refs):
        return None, plant.GetPositions(plant_context)[self._q_index]


class PostureTask(JointPostureTask):
    """``a_des = kp (q_nominal - q) - kd v`` of the actuated joints, rad/s^2."""

    def __init__(self, name, config: "PostureTaskConfig", model):
        super().__init__(name, config, model.actuated_selection.copy(),
                         model.actuated_q_index, model.actuated_v_index,
                         model.q_nominal[model.actuated_q_index].copy())


@dataclasses.dataclass
class PostureTaskConfig(TaskConfig):
    """Weight, stiffness (1/s^2) and damping (1/s) of the posture task."""

    task: typing.ClassVar[type] = PostureTask

    weight: float = nonnegative(0.02)
    kp: float = nonnegative(50.0)
    kd: float = nonnegative(10.0)
