"""CoM task: track the Stage-1 plan's CoM position, velocity and acceleration (3 rows)."""

# No `from __future__ import annotations` in task files: yaml_load_typed reads the
# config group's field types at run time.
import dataclasses
import typing

from drake_handmpc.core.checks import nonnegative, positive
from drake_handmpc.whole_body.tasks.base import GainTask, TaskConfig, pd3


class ComTask(GainTask):
    """``a_des = a_plan + kp (p_plan - p_com) + kd (v_plan - v_com)``, m/s^2, world."""

    num_rows = 3

    def __init__(self, name, config: "ComTaskConfig", model):
        super().__init__(name, config)
        self._instances = [model.frames.model_instance]

    def fill(self, kin, refs, rows, start):
        stop = start + 3
        desired = refs.com_desired.tolist()
        rows.J[start:stop] = kin.J_com
        rows.jdv[start:stop] = kin.Jdv_com
        rows.a_des[start:stop] = pd3(desired[6:9], desired[0:3], kin.p_WCcm.tolist(),
                                     desired[3:6], kin.v_WCcm.tolist(), self.kp, self.kd)

    def measure(self, plant, plant_context, refs):
        return None, plant.CalcCenterOfMassPositionInWorld(plant_context, self._instances)


@dataclasses.dataclass
class ComTaskConfig(TaskConfig):
    """Weight, stiffness (1/s^2) and damping (1/s) of the CoM task.

    Measured on the 31-DoF model (walk_in_place, reach): weights com 100 / posture 0.5
    let the posture task hold the CoM back (walking in place fell within 3.5 s, the hand
    force held 8 % high); com 2000 / posture 0.02 walk 10 s and hold the hand force
    within 1 %.
    """

    task: typing.ClassVar[type] = ComTask

    weight: float = positive(2000.0)
    kp: float = nonnegative(100.0)
    kd: float = nonnegative(20.0)
