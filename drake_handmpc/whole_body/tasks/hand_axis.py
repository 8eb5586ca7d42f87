"""Hand axis task: the hand's wrist-to-palm axis into the chosen surface (2 angular rows).

The palm is a sphere past the wrist, so the contact does not depend on the hand's
orientation, but the wrist does: held with its axis along the wall, the hand leaves the
forearm's end (the wrist) as close to the wall as the palm's centre, and with the palm
pressed into the compliant contact the forearm's end enters the wall. This task turns
the axis ``a`` (the hand body's -z, from the wrist toward the palm) toward the surface,
``-n`` with ``n`` the chosen candidate's outward normal, so the wrist stays the hand's
length behind the palm. Its two rows are the angular acceleration about the two
directions normal to ``a``: the spin about the axis is left to the posture task.

Active while the hand tracks its target (reaching, releasing, or in contact with the
hand force outside the QP) and the command has a candidate; off by default (ours; the
paper's controller has no hand orientation task).
"""

import dataclasses
import math
import typing

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from drake_handmpc.core.checks import flag, nonnegative, positive
from drake_handmpc.core.contacts import rotation_from_normal
from drake_handmpc.whole_body.tasks.base import GainTask, TaskConfig

_ZERO3 = np.zeros(3)


def axis_error(axis, target) -> np.ndarray:
    """The rotation vector (rad, world) that turns unit ``axis`` onto unit ``target`` by
    the shortest arc: ``angle * (axis x target) / |axis x target|``; zero when they are
    aligned, and about an axis normal to ``axis`` when they are opposed."""
    axis = np.asarray(axis, dtype=float)
    target = np.asarray(target, dtype=float)
    cross = np.cross(axis, target)
    sine = float(np.linalg.norm(cross))
    cosine = float(axis @ target)
    angle = math.atan2(sine, cosine)
    if sine < 1e-12:
        if cosine > 0.0:
            return np.zeros(3)
        return angle * normal_pair(axis)[0]
    return cross * (angle / sine)


def normal_pair(axis) -> np.ndarray:
    """(2, 3): two unit vectors normal to unit ``axis`` and to each other, the tangent
    columns of :func:`~drake_handmpc.core.contacts.rotation_from_normal`."""
    return rotation_from_normal(axis)[:, :2].T


class HandAxisTask(GainTask):
    """``u_i . (kp e - kd w)`` about the two directions ``u_i`` normal to the hand's axis,
    rad/s^2, world; ``e`` = :func:`axis_error` of the axis onto ``-n``."""

    num_rows = 2

    def __init__(self, name, config: "HandAxisTaskConfig", model):
        super().__init__(name, config)
        self.enabled = config.enabled
        self._plant = model.plant
        self._palm = model.frames.palm_frame
        self._world = model.plant.world_frame()

    def active(self, refs):
        return self.enabled and refs.hand_tracking and refs.hand_normal @ refs.hand_normal > 0.25

    def rows(self, plant_context, v, normal):
        """(2, nv) J, (2,) Jdot v and (2,) a_des at ``plant_context`` (its state, with
        velocities ``v``) for the outward normal ``normal`` (3,)."""
        kV = JacobianWrtVariable.kV
        J_w = self._plant.CalcJacobianSpatialVelocity(
            plant_context, kV, self._palm, _ZERO3, self._world, self._world)[:3]
        bias = self._plant.CalcBiasSpatialAcceleration(
            plant_context, kV, self._palm, _ZERO3, self._world, self._world).rotational()
        R = self._palm.CalcRotationMatrixInWorld(plant_context).matrix()
        axis = -R[:, 2]
        n = np.asarray(normal, dtype=float)
        target = -n / np.linalg.norm(n)
        w = J_w @ v
        a_des = self.kp * axis_error(axis, target) - self.kd * w
        U = normal_pair(axis)
        return U @ J_w, U @ bias, U @ a_des

    def fill(self, kin, refs, rows, start):
        stop = start + 2
        J, jdv, a_des = self.rows(refs.plant_context, kin.v, refs.hand_normal)
        rows.J[start:stop] = J
        rows.jdv[start:stop] = jdv
        rows.a_des[start:stop] = a_des

    def measure(self, plant, plant_context, refs):
        return self._palm.CalcRotationMatrixInWorld(plant_context).matrix(), None


@dataclasses.dataclass
class HandAxisTaskConfig(TaskConfig):
    """Switch, weight, stiffness (1/s^2) and damping (1/s) of the hand axis task (ours).

    Off by default. The wrist's three joints can meet it alone. Gains: critically damped
    (kd^2 = 4 kp). With weight 1, kp 100 and kd 20 the demo's hand touched 3 times in 2
    planned contacts and the palm struck the wall of one push-sweep cell (1 step, phase
    0, 150 N) with 473 N of normal force (339 N without the task); with these values the
    demo touches once and that push recovers within the contact's limits.
    """

    task: typing.ClassVar[type] = HandAxisTask

    enabled: bool = flag(False)
    weight: float = positive(0.2)
    kp: float = nonnegative(25.0)
    kd: float = nonnegative(10.0)
