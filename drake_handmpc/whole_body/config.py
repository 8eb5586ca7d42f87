"""Configuration of the 1 kHz whole-body inverse-dynamics controller (paper Sec. V-C).

One dataclass with one nested group per task (``com``, ``pelvis``, ...), loadable with
``pydrake.common.yaml.yaml_load_typed``; call ``validate()`` after loading (the loader
accepts NaN and negative numbers). Each field declares its own check
(``core.checks``), so validation is one loop over the fields and groups.

The task groups, in field order, are the controller's task stack: adding a task is one
module under ``whole_body/tasks/`` plus one group field here (or in a subclass).
"""

# No `from __future__ import annotations`: yaml_load_typed reads the field types at run
# time and does not resolve string annotations.
import dataclasses

from drake_handmpc.core.checks import (
    nonnegative,
    nonnegative_int,
    one_of,
    positive,
    positive_int,
    validate_fields,
)
from drake_handmpc.whole_body.clearance import ArmClearanceConfig
from drake_handmpc.whole_body.tasks.angular_momentum import AngularMomentumTaskConfig
from drake_handmpc.whole_body.tasks.base import TaskConfig
from drake_handmpc.whole_body.tasks.com import ComTaskConfig
from drake_handmpc.whole_body.tasks.free_arm import FreeArmTaskConfig
from drake_handmpc.whole_body.tasks.hand_axis import HandAxisTaskConfig
from drake_handmpc.whole_body.tasks.hand_position import HandPositionTaskConfig
from drake_handmpc.whole_body.tasks.pelvis import PelvisTaskConfig
from drake_handmpc.whole_body.tasks.posture import PostureTaskConfig
from drake_handmpc.whole_body.tasks.swing_foot import SwingFootTaskConfig
from drake_handmpc.whole_body.tasks.torso import TorsoTaskConfig

HAND_FORCE_MODES = ("feedback", "in_qp")
FEEDBACK_FORCE_IN_DYNAMICS = ("none", "desired", "measured")
DYNAMICS = ("drake", "pinocchio")


def _group(cls):
    return dataclasses.field(default_factory=cls)


@dataclasses.dataclass
class WholeBodyControllerConfig:
    """Gains, weights and limits of the whole-body inverse-dynamics QP.

    Task weights are dimensionless multipliers on squared acceleration errors
    (1/s^4 after the units of the task); gains follow the PD form
    ``a_des = a_ref + kp (x_ref - x) + kd (v_ref - v)``.
    """

    # Control period, in seconds (the paper: 1 kHz).
    control_period_s: float = positive(0.001, maximum=0.1)

    # Where each tick's mass matrix, bias, Jacobians and Jdot v come from: "drake"
    # (MultibodyPlant calls on the controller's own plant context, the reference) or
    # "pinocchio" (the humanoid's URDF in Pinocchio, checked against the plant when the
    # controller is built; equal to round-off).
    dynamics: str = one_of("drake", DYNAMICS)

    # The tasks, one group each, in stack order (fixed tasks are moved first).
    posture: PostureTaskConfig = _group(PostureTaskConfig)
    # The arm that makes no contact (the one opposite the controller's ``hand``, the
    # scenario's hand.side) toward its nominal angles.
    free_arm: FreeArmTaskConfig = _group(FreeArmTaskConfig)
    pelvis: PelvisTaskConfig = _group(PelvisTaskConfig)
    com: ComTaskConfig = _group(ComTaskConfig)
    swing_foot: SwingFootTaskConfig = _group(SwingFootTaskConfig)
    torso: TorsoTaskConfig = _group(TorsoTaskConfig)
    hand_position: HandPositionTaskConfig = _group(HandPositionTaskConfig)
    # The hand's wrist-to-palm axis into the chosen surface (ours; off by default).
    hand_axis: HandAxisTaskConfig = _group(HandAxisTaskConfig)
    # The whole body's angular momentum about its CoM damped toward zero (ours; off by
    # default).
    angular_momentum: AngularMomentumTaskConfig = _group(AngularMomentumTaskConfig)

    # The elbows kept off the surfaces by inequality rows (ours; the paper has none).
    arm_clearance: ArmClearanceConfig = _group(ArmClearanceConfig)

    # Hand force: "feedback" (the paper's law tau = tau_qp + J_c^T (f_c + P (f_c - f_meas)))
    # or "in_qp" (beyond the paper: the hand force and its friction cone inside the QP).
    hand_force_mode: str = one_of("feedback", HAND_FORCE_MODES)
    # Force feedback gain P of the paper's law, dimensionless.
    force_feedback_gain: float = nonnegative(1.0)
    # "feedback" mode: the commanded force's part along the surface is kept within this
    # fraction of the candidate's mu times the measured normal force (0: not limited).
    feedback_cone_fraction: float = nonnegative(0.0)
    # "feedback" mode: which hand force the QP's equations of motion carry while in
    # contact: "none" (the paper: the QP plans as if the palm were free, and the law's
    # torque is added after it), "desired" (the planned force f_d) or "measured"
    # (f_meas), either clipped to the candidate's cone and limit. With one, the feet's
    # forces are planned knowing the hand's push on the body, and only the law's
    # remainder is added after the QP.
    feedback_force_in_dynamics: str = one_of("none", FEEDBACK_FORCE_IN_DYNAMICS)
    # Weight of ||f_hand - f_desired||^2 in the "in_qp" mode, per N^2.
    hand_force_weight: float = nonnegative(1.0)
    # Friction coefficient of the hand on the wall (paper: mu = 1), dimensionless.
    hand_friction_mu: float = positive(1.0)
    # Upper bound on the hand normal force in the "in_qp" mode when the hand command
    # carries no candidate (with one, its max_normal_force_n), in newtons.
    hand_max_normal_force_n: float = positive(200.0)

    # Friction coefficient used for the foot pyramids, dimensionless. Keep it below the
    # simulated ground friction so the planned forces stay inside the real cone.
    foot_friction_mu: float = positive(0.7)
    # Minimum normal force per stance-sole corner, in newtons (keeps the feet loaded).
    min_corner_normal_force_n: float = nonnegative(0.0)
    # Velocity damping of the stance-foot acceleration constraint, in 1/s
    # (a_F = -kd V_F, so a foot that starts to slide is brought back to rest).
    stance_foot_kd: float = nonnegative(10.0)

    # Regularisation weights (keep the Hessian positive definite).
    acceleration_regularization: float = positive(1e-4)
    force_regularization: float = positive(1e-5)

    # Torque limits are scale * effort limit of each actuator, dimensionless in (0, inf).
    torque_limit_scale: float = positive(1.0)

    # Fallback after a failed solve: hold the previous torque for this many ticks,
    # then gravity compensation with joint damping (N m s / rad).
    fallback_hold_ticks: int = nonnegative_int(5)
    fallback_joint_damping: float = nonnegative(5.0)

    # daqp iteration limit per solve.
    qp_iteration_limit: int = positive_int(1000)

    def task_groups(self) -> list:
        """``(name, TaskConfig)`` of every task group, in field order."""
        return [(item.name, getattr(self, item.name)) for item in dataclasses.fields(self)
                if isinstance(getattr(self, item.name), TaskConfig)]

    def validate(self) -> "WholeBodyControllerConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        validate_fields(self, "whole_body")
        self.arm_clearance.validate_relations("whole_body.arm_clearance")
        return self
