"""Configuration of the 1 kHz whole-body inverse-dynamics controller (paper Sec. V-C).

One dataclass, loadable with ``pydrake.common.yaml.yaml_load_typed``; call
``validate()`` after loading (the loader accepts NaN and negative numbers).
"""

# No `from __future__ import annotations`: yaml_load_typed reads the field types at run
# time and does not resolve string annotations.
import dataclasses

from drake_handmpc.errors import ConfigError
from drake_handmpc.validation import (
    require_nonnegative,
    require_positive,
    require_positive_int,
)

HAND_FORCE_MODES = ("feedback", "in_qp")
HANDS = ("left", "right")


@dataclasses.dataclass
class WholeBodyControllerConfig:
    """Gains, weights and limits of the whole-body inverse-dynamics QP.

    Task weights are dimensionless multipliers on squared acceleration errors
    (1/s^4 after the units of the task); gains follow the PD form
    ``a_des = a_ref + kp (x_ref - x) + kd (v_ref - v)``.
    """

    # Control period, in seconds (the paper: 1 kHz).
    control_period_s: float = 0.001

    # CoM task: weight, stiffness in 1/s^2, damping in 1/s. Measured on the 31-DoF model
    # (walk_in_place, reach): weights com 100 / posture 0.5 let the posture task hold the
    # CoM back (walking in place fell within 3.5 s, the hand force held 8 % high);
    # com 2000 / posture 0.02 walk 10 s and hold the hand force within 1 %.
    com_weight: float = 2000.0
    com_kp: float = 100.0
    com_kd: float = 20.0

    # Swing-foot task (6 rows: angular then translational).
    swing_weight: float = 100.0
    swing_kp: float = 400.0
    swing_kd: float = 40.0
    # Apex height of the swing trajectory above the straight line liftoff->touchdown, in m.
    swing_apex_height_m: float = 0.06

    # Pelvis and torso orientation tasks (3 angular rows each).
    pelvis_weight: float = 20.0
    pelvis_kp: float = 200.0
    pelvis_kd: float = 30.0
    torso_weight: float = 10.0
    torso_kp: float = 200.0
    torso_kd: float = 30.0

    # Posture task on every actuated joint, toward the nominal configuration.
    posture_weight: float = 0.02
    posture_kp: float = 50.0
    posture_kd: float = 10.0

    # Hand position task while reaching / in contact.
    hand_weight: float = 20.0
    hand_kp: float = 150.0
    hand_kd: float = 25.0
    # Stiffness of the hand position task while in contact ("feedback" mode), 1/s^2. The
    # target of a press lies inside the wall, so any stiffness adds an untracked force;
    # 0 leaves only damping and the force comes from the feedback law alone.
    hand_contact_kp: float = 0.0
    # Which hand makes the contact: "left" or "right".
    hand: str = "right"

    # Hand force: "feedback" (the paper's law tau = tau_qp + J_c^T (f_c + P (f_c - f_meas)))
    # or "in_qp" (beyond the paper: the hand force and its friction cone inside the QP).
    hand_force_mode: str = "feedback"
    # Force feedback gain P of the paper's law, dimensionless.
    force_feedback_gain: float = 1.0
    # Weight of ||f_hand - f_desired||^2 in the "in_qp" mode, per N^2.
    hand_force_weight: float = 1.0
    # Friction coefficient of the hand on the wall (paper: mu = 1), dimensionless.
    hand_friction_mu: float = 1.0
    # Upper bound on the hand normal force in the "in_qp" mode, in newtons.
    hand_max_normal_force_n: float = 200.0

    # Friction coefficient used for the foot pyramids, dimensionless. Keep it below the
    # simulated ground friction so the planned forces stay inside the real cone.
    foot_friction_mu: float = 0.7
    # Minimum normal force per stance-sole corner, in newtons (keeps the feet loaded).
    min_corner_normal_force_n: float = 0.0
    # Velocity damping of the stance-foot acceleration constraint, in 1/s
    # (a_F = -kd V_F, so a foot that starts to slide is brought back to rest).
    stance_foot_kd: float = 10.0

    # Regularisation weights (keep the Hessian positive definite).
    acceleration_regularization: float = 1e-4
    force_regularization: float = 1e-5

    # Torque limits are scale * effort limit of each actuator, dimensionless in (0, inf).
    torque_limit_scale: float = 1.0

    # Fallback after a failed solve: hold the previous torque for this many ticks,
    # then gravity compensation with joint damping (N m s / rad).
    fallback_hold_ticks: int = 5
    fallback_joint_damping: float = 5.0

    # daqp iteration limit per solve.
    qp_iteration_limit: int = 1000

    def validate(self) -> "WholeBodyControllerConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        prefix = "whole_body"
        for name in (
            "control_period_s",
            "com_weight",
            "swing_weight",
            "pelvis_weight",
            "torso_weight",
            "hand_weight",
            "hand_friction_mu",
            "hand_max_normal_force_n",
            "foot_friction_mu",
            "acceleration_regularization",
            "force_regularization",
            "torque_limit_scale",
        ):
            require_positive(f"{prefix}.{name}", getattr(self, name))
        for name in (
            "com_kp",
            "com_kd",
            "swing_kp",
            "swing_kd",
            "swing_apex_height_m",
            "pelvis_kp",
            "pelvis_kd",
            "torso_kp",
            "torso_kd",
            "posture_weight",
            "posture_kp",
            "posture_kd",
            "hand_kp",
            "hand_kd",
            "hand_contact_kp",
            "force_feedback_gain",
            "hand_force_weight",
            "min_corner_normal_force_n",
            "stance_foot_kd",
            "fallback_joint_damping",
        ):
            require_nonnegative(f"{prefix}.{name}", getattr(self, name))
        if self.control_period_s > 0.1:
            raise ConfigError(
                f"{prefix}.control_period_s={self.control_period_s!r} must be <= 0.1 s"
            )
        if self.hand_force_mode not in HAND_FORCE_MODES:
            raise ConfigError(
                f"{prefix}.hand_force_mode={self.hand_force_mode!r} must be one of "
                f"{HAND_FORCE_MODES}"
            )
        if self.hand not in HANDS:
            raise ConfigError(f"{prefix}.hand={self.hand!r} must be one of {HANDS}")
        if isinstance(self.fallback_hold_ticks, bool) or not isinstance(
            self.fallback_hold_ticks, int
        ) or self.fallback_hold_ticks < 0:
            raise ConfigError(
                f"{prefix}.fallback_hold_ticks={self.fallback_hold_ticks!r} must be an "
                "integer >= 0"
            )
        require_positive_int(f"{prefix}.qp_iteration_limit", self.qp_iteration_limit)
        return self
