"""A whole-body task added in one file: one joint toward a target angle (1 row).

With one group field in a configuration (``WholeBodyControllerConfig`` or a subclass)
the controller builds it into its task stack; nothing else changes.
"""

import dataclasses

import numpy as np

from drake_handmpc.core.checks import finite, nonempty_text, nonnegative
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.whole_body.tasks.base import Task, TaskConfig


@dataclasses.dataclass
class JointTargetTaskConfig(TaskConfig):
    """One joint toward ``target_rad``: weight, stiffness (1/s^2), damping (1/s)."""

    joint: str = nonempty_text("left_elbow")
    target_rad: float = finite(0.0)
    weight: float = nonnegative(0.0)
    kp: float = nonnegative(50.0)
    kd: float = nonnegative(10.0)

    def build(self, name, model):
        return JointTargetTask(name, self, model)


class JointTargetTask(Task):
    """``a_des = kp (target - q_j) - kd v_j``, rad/s^2."""

    num_rows = 1

    def __init__(self, name, config: JointTargetTaskConfig, model):
        plant = model.plant
        if not plant.HasJointNamed(config.joint):
            raise ConfigError(f"whole_body.{name}.joint={config.joint!r} is not in the plant")
        joint = plant.GetJointByName(config.joint)
        self.name = name
        self.weight = config.weight
        self.kp, self.kd, self.target = config.kp, config.kd, config.target_rad
        self.q_index, self.v_index = joint.position_start(), joint.velocity_start()
        self._row = np.zeros(plant.num_velocities())
        self._row[self.v_index] = 1.0

    def fill(self, kin, refs, rows, start):
        rows.J[start] = self._row
        rows.jdv[start] = 0.0
        rows.a_des[start] = (self.kp * (self.target - kin.q[self.q_index])
                             - self.kd * kin.v[self.v_index])

    def measure(self, plant, plant_context, refs):
        return None, plant.GetPositions(plant_context)[self.q_index: self.q_index + 1]
