"""Free-arm posture task: the arm that makes no contact toward its nominal angles (one row
per joint between the torso and that arm's palm).

Why a task of its own: the posture task's weight (0.02) leaves every joint nearly free,
and the free arm is the cheapest mass the QP can move. After the hand strikes the wall
the CoM task first swings it (its J has the arm's columns); then the floating-base
dynamics do: the torso and pelvis orientation tasks ask for base angular accelerations
the feet's forces cannot give, and the arm's reaction provides them (with either task's
weight near zero the fling is gone). Its rows select joint velocities, so J and the
weight are constant: the task is fixed and the stack caches its Gram matrix.
"""

import dataclasses
import typing

import numpy as np

from drake_handmpc.core.checks import nonnegative
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.whole_body.tasks.base import TaskConfig
from drake_handmpc.whole_body.tasks.posture import JointPostureTask

_OTHER_SIDE = {"left": "right", "right": "left"}


def free_arm_joints(plant, palm_frame) -> list:
    """The 1-DoF joints on the kinematic path from the torso to the palm of the arm
    opposite ``palm_frame`` (the contact hand's palm, named ``<side>_palm``), torso
    side first. Raises ConfigError when that palm or the torso is missing."""
    side = palm_frame.name().split("_", 1)[0]
    if side not in _OTHER_SIDE:
        raise ConfigError(f"palm frame {palm_frame.name()!r} is not named left_/right_palm")
    instance = palm_frame.model_instance()
    free_palm_name = f"{_OTHER_SIDE[side]}_palm"
    if not plant.HasFrameNamed(free_palm_name, instance) or not plant.HasBodyNamed(
            "torso", instance):
        raise ConfigError(f"the plant has no {free_palm_name!r} frame or 'torso' body for "
                          "the free-arm task")
    torso = plant.GetBodyByName("torso", instance).index()
    inboard = {}
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        inboard[joint.child_body().index()] = joint
    body = plant.GetFrameByName(free_palm_name, instance).body().index()
    chain = []
    while body != torso:
        if body not in inboard:
            raise ConfigError(f"{free_palm_name!r} does not hang from the torso")
        joint = inboard[body]
        if joint.num_velocities() == 1:
            chain.append(joint)
        body = joint.parent_body().index()
    return chain[::-1]


class FreeArmTask(JointPostureTask):
    """``a_des = kp (q_nominal - q) - kd v`` of the free arm's joints, rad/s^2."""

    def __init__(self, name, config: "FreeArmTaskConfig", model):
        plant = model.plant
        joints = free_arm_joints(plant, model.frames.palm_frame)
        self.joint_names = tuple(joint.name() for joint in joints)
        q_index = np.array([joint.position_start() for joint in joints])
        v_index = np.array([joint.velocity_start() for joint in joints])
        jacobian = np.zeros((len(joints), plant.num_velocities()))
        jacobian[np.arange(len(joints)), v_index] = 1.0
        super().__init__(name, config, jacobian, q_index, v_index,
                         np.asarray(model.q_nominal, dtype=float)[q_index].copy())


@dataclasses.dataclass
class FreeArmTaskConfig(TaskConfig):
    """Weight, stiffness (1/s^2) and damping (1/s) of the free arm's posture task
    (weight 0: the arm is held by the posture task alone).

    Measured on the shipped demo (``drake-handmpc demo``, 6 s) with the torso task at
    weight 1: the free arm's largest joint excursion from nominal 2.69 rad at weight 0
    (torso 10), 0.18 rad at 0.5. Holding the arm without softening the torso task
    (weight 0.5, 2 or 20, torso 10) kept it down (0.27-0.35 rad in the first 4 s) but
    raised the peak hand force from 190.7 N to 220-259 N: the torso's demand then went
    through the hand and the legs.
    """

    task: typing.ClassVar[type] = FreeArmTask

    weight: float = nonnegative(0.5)
    kp: float = nonnegative(50.0)
    kd: float = nonnegative(14.0)
