"""What QP1 and QP2 share: the result type, the trajectory checks, eq. 8's force line
and the constants (see :mod:`drake_handmpc.contact_force`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.core.validation import require_finite_array

FOOT_LOAD_MARGIN = 0.05
"""The hand may carry at most (1 - 0.05) m g upward: the feet keep 5 % of the weight.

Eq. 7 divides by m g - f_z; near zero the ZMP is undefined and the feet unloaded.
"""

FEASIBILITY_TOLERANCE_N = 1e-9
"""Slack in N (or N per unit coefficient) allowed on a constraint row when deciding feasibility."""

FORMULATIONS = ("qp1", "qp2")
QP2_METHODS = ("daqp", "enumerate")


@dataclass(frozen=True)
class ContactForceResult:
    """The force a single candidate must apply over the K steps of a Delta Z trajectory.

    Fields:
        formulation: "qp1" or "qp2".
        forces: (K, 3) force on the robot at the contact, world frame, N (zero where infeasible).
        surface_forces: (K, 3) the same force as (f_b, f_t, f_n), N.
        s_z: (K, 2) the slack S_z in m (zeros for QP1 and infeasible steps).
        zmp_shift: (K, 2) the shift eq. 7 gives for ``forces``, m (Delta Z + S* for QP2).
        feasible: (K,) bool per step.
        step_costs: (K,) f_b^2 + f_t^2 + kappa f_n^2 in N^2 (inf where infeasible).
        cost: sum of step_costs in N^2, inf unless every step is feasible.
        feasible_cost: sum over the feasible steps only, N^2.
        relaxation_force_error_n: QP2 only (0 for QP1): max over steps of
            |W - S_z f_z| / p_z in N, the gap between the returned force and the
            exact bilinear map with the returned S_z and f_z.
        solver_status: tuple of K short strings (e.g. "closed_form", "daqp:1").
    """

    formulation: str
    forces: np.ndarray
    surface_forces: np.ndarray
    s_z: np.ndarray
    zmp_shift: np.ndarray
    feasible: np.ndarray
    step_costs: np.ndarray
    cost: float
    feasible_cost: float
    relaxation_force_error_n: float
    solver_status: tuple[str, ...]

    @property
    def success(self) -> bool:
        """True when every step has a force inside the cone."""
        return bool(np.all(self.feasible))


def validate_trajectory(delta_zmp, com_position, com_acceleration):
    """Checks and returns (delta (K,2), com (K,3), cdd (K,2)) as float arrays.

    Raises ConfigError naming the field on NaN, wrong shapes, mismatched K or
    a CoM height <= 0.
    """
    delta = require_finite_array("delta_zmp", delta_zmp, (None, 2))
    com = require_finite_array("com_position", com_position, (None, 3))
    cdd = require_finite_array("com_acceleration", com_acceleration, (None, 2))
    K = delta.shape[0]
    if K == 0:
        raise ConfigError("delta_zmp has K=0 steps: at least one step is needed")
    if com.shape[0] != K:
        raise ConfigError(
            f"com_position has K={com.shape[0]} steps but delta_zmp has K={K}"
        )
    if cdd.shape[0] != K:
        raise ConfigError(
            f"com_acceleration has K={cdd.shape[0]} steps but delta_zmp has K={K}"
        )
    if np.any(com[:, 2] <= 0.0):
        raise ConfigError(f"com_position c_z={np.min(com[:, 2])!r} must be > 0 m")
    return delta, com, cdd


def force_line(positions, delta, com, cdd, mass):
    """Eq. 8 per candidate and step: ``f_xy = a f_z + o``.

    Args:
        positions: (N, 3) contact points in m (p_z > 0, already validated).
        delta: (K, 2) m. com: (K, 3) m. cdd: (K, 2) m/s^2. mass: kg.
    Returns:
        (a, o): (N, K, 2) dimensionless and (N, K, 2) in N.
    """
    p_z = positions[:, None, 2:3]
    lever = com[:, 2:3] * cdd / GRAVITY - com[:, :2] - delta  # (K, 2)
    a = (positions[:, None, :2] + lever[None]) / p_z
    o = (mass * GRAVITY) * delta[None] / p_z
    return a, o
