"""The hand-contact force of the paper's Sec. IV-C: QP1 (exact ZMP shift) and QP2 (slack box).

Given the ZMP shift ``Delta Z`` (K, 2) that Stage 1 asks for, one candidate
contact point ``p`` with surface frame ``R_WS = [b t n]``, and the CoM plan,
find per step the force ``f`` (on the robot, world frame, N) that minimizes
``f_b^2 + f_t^2 + kappa f_n^2`` inside the candidate's friction pyramid.

QP1: eq. 8 makes the force a line in the world-z component f_z,
``f_xy = a f_z + o`` with ``a = (p_xy + c_z cdd_xy / g - c_xy - DZ) / p_z`` and
``o = m g DZ / p_z``. In the surface frame ``f_S = R_WS^T f = g f_z + h`` is
still affine in f_z, so the cost is a 1-D convex quadratic and every pyramid
row a half-line: the optimum is the unconstrained minimizer clamped to an
interval. Solved exactly in closed form, vectorized over steps (and, in
:mod:`contact_planner`, over candidates).

QP2: the ZMP may land anywhere in a box ``|S_z| <= s`` around the target.
Replacing DZ by DZ + S_z in eq. 8 gives (derived here; the paper's printed
equation has the opposite sign on the S_z f_z term)::

    f_xy = a f_z + o + (m g S_z - S_z f_z) / p_z .

With ``W = S_z f_z`` relaxed by its four McCormick inequalities over
``S_z in [-s, s]`` and ``f_z in [f_z_lo, f_z_hi]`` (the range of f_z over the
pyramid, capped below m g), each step is a QP in ``x = (f_z, S_x, S_y, W_x,
W_y)``, solved with daqp. ``relaxation_force_error_n`` is
``max |W - S_z f_z| / p_z``: how far the returned force is from the force the
exact bilinear map gives with the returned S_z and f_z.

A fact used by the vectorized solver :func:`solve_qp2_force_space`: the
McCormick envelope of one bilinear term over a box is the convex hull of the
four corner points, whose image under ``u = m g S - W`` at fixed f_z is exactly
``|u| <= s (m g - f_z)``. The relaxation therefore loses nothing in force
space: every relaxed force is reached exactly by the slack
``S* = (m g S - W) / (m g - f_z)``, which lies in the box. The optimal force and
cost of the relaxed QP equal those of the 3-variable QP in f with the linear
constraints ``|f_i - a_i f_z - o_i| <= (s / p_z)(m g - f_z)``. The tests check
this equality against daqp on the literal 5-variable QP; the non-zero
relaxation error only reflects which of the equal-cost (S_z, W) a solver
returns.

Infeasible steps: a step whose constraints admit no force is marked
``feasible[k] = False`` and gets zero force (the hand pushes only where it
helps within its cone); the result is then infeasible as a whole
(``success`` False, ``cost`` inf), because the planner's MIQP requires the
friction cone at every step of the chosen candidate. ``feasible_cost`` still
sums the feasible steps for diagnostics.

Layout: :mod:`.common` holds the result type, the trajectory checks and eq. 8's force
line; :mod:`.qp1` the closed form and its 1 kHz form; :mod:`.qp2` the daqp and
force-space solvers; this module the validated entry point :func:`solve_contact_force`.
Every public name is importable from ``drake_handmpc.contact_force``.

Units: m, s, kg, N throughout. Nothing here prints.

May import: core.
"""

from __future__ import annotations

import numpy as np

from drake_handmpc.contact_force.common import (
    FEASIBILITY_TOLERANCE_N,
    FOOT_LOAD_MARGIN,
    FORMULATIONS,
    QP2_METHODS,
    ContactForceResult,
    force_line,
    validate_trajectory,
)
from drake_handmpc.contact_force.qp1 import Qp1ContactForce, qp1_closed_form, qp1_world_kernel
from drake_handmpc.contact_force.qp2 import (
    _solve_qp2_daqp,
    mccormick_rows,
    project_origin_onto_polytope,
    qp2_force_space_constraints,
    qp2_step_matrices,
    solve_qp2_force_space,
    vertical_force_bounds,
)
from drake_handmpc.core.contacts import ContactCandidate
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.core.validation import require_nonnegative, require_positive

__all__ = [
    "FEASIBILITY_TOLERANCE_N", "FOOT_LOAD_MARGIN", "FORMULATIONS", "QP2_METHODS",
    "ContactForceResult", "Qp1ContactForce", "force_line", "mccormick_rows",
    "project_origin_onto_polytope", "qp1_closed_form", "qp1_world_kernel",
    "qp2_force_space_constraints", "qp2_step_matrices", "solve_contact_force",
    "solve_qp2_force_space", "validate_trajectory", "vertical_force_bounds",
]

# --- public entry point -----------------------------------------------------------------------


def solve_contact_force(
    candidate: ContactCandidate,
    delta_zmp,
    com_position,
    com_acceleration,
    *,
    mass: float,
    kappa: float,
    formulation: str = "qp1",
    zmp_slack_bound: float = 0.02,
    qp2_method: str = "daqp",
) -> ContactForceResult:
    """The optimal hand force at one candidate for every step of a Delta Z trajectory.

    Args:
        candidate: the contact point, frame, friction and force limit.
        delta_zmp: (K, 2) requested ZMP shift Delta Z in m.
        com_position: (K, 3) planned CoM c in m (c_z > 0).
        com_acceleration: (K, 2) planned horizontal CoM acceleration in m/s^2.
        mass: robot mass in kg.
        kappa: weight of f_n^2 in the cost (> 0, dimensionless).
        formulation: "qp1" (exact shift) or "qp2" (slack box |S_z| <= bound).
        zmp_slack_bound: s in m (>= 0), QP2 only.
        qp2_method: "daqp" (the literal 5-variable McCormick QP per step) or
            "enumerate" (the exact force-space solver; no S_z from a solver,
            s_z is then the exact slack S*).
    Returns:
        :class:`ContactForceResult`.
    """
    if not isinstance(candidate, ContactCandidate):
        raise ConfigError(f"candidate={candidate!r} must be a ContactCandidate")
    delta, com, cdd = validate_trajectory(delta_zmp, com_position, com_acceleration)
    mass = require_positive("mass", mass)
    kappa = require_positive("kappa", kappa)
    if formulation not in FORMULATIONS:
        raise ConfigError(f"formulation={formulation!r} must be one of {FORMULATIONS}")
    slack = require_nonnegative("zmp_slack_bound", zmp_slack_bound)
    if qp2_method not in QP2_METHODS:
        raise ConfigError(f"qp2_method={qp2_method!r} must be one of {QP2_METHODS}")
    K = delta.shape[0]
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * mass * GRAVITY
    positions = candidate.position[None]
    rotations = candidate.rotation[None]
    a, o = force_line(positions, delta, com, cdd, mass)
    relaxation = 0.0
    if formulation == "qp1":
        f_z, feasible, *_ = qp1_closed_form(
            rotations, np.array([candidate.mu]), np.array([candidate.max_normal_force]),
            a, o, kappa, f_z_cap,
        )
        f_z, feasible = f_z[0], feasible[0]
        forces = np.concatenate([a[0] * f_z[:, None] + o[0], f_z[:, None]], axis=1)
        forces = np.where(feasible[:, None], forces, 0.0)
        s_z = np.zeros((K, 2))
        status = ("closed_form",) * K
    elif qp2_method == "daqp":
        forces, s_z, feasible, relaxation, status = _solve_qp2_daqp(
            candidate, a[0], o[0], mass, kappa, slack, f_z_cap
        )
    else:
        forces, feasible, _, s_z = solve_qp2_force_space(
            np.broadcast_to(candidate.rotation, (K, 3, 3)), np.full(K, candidate.mu),
            np.full(K, candidate.max_normal_force), a[0], o[0],
            np.full(K, candidate.position[2]), mass, kappa, slack, f_z_cap,
        )
        status = ("enumerate",) * K
    return _finish(formulation, candidate, forces, s_z, feasible, kappa, mass, com, cdd,
                   relaxation, status)


def _finish(formulation, candidate, forces, s_z, feasible, kappa, mass, com, cdd, relaxation,
            status) -> ContactForceResult:
    if not np.all(np.isfinite(forces)):  # never emit NaN: drop the step instead
        bad = ~np.all(np.isfinite(forces), axis=1)
        feasible = feasible & ~bad
        forces = np.where(bad[:, None], 0.0, forces)
        s_z = np.where(bad[:, None], 0.0, s_z)
    surface = forces @ candidate.rotation
    weights = np.array([1.0, 1.0, kappa])
    step_costs = np.where(feasible, (surface * surface) @ weights, np.inf)
    feasible_cost = float(np.sum(step_costs[feasible]))
    cost = feasible_cost if np.all(feasible) else float("inf")
    # Eq. 7 on the returned forces (f_z <= cap < m g, so the denominator is positive).
    mg = mass * GRAVITY
    lever = com[:, :2] - com[:, 2:3] * cdd / GRAVITY - candidate.position[:2]
    zmp_shift = (candidate.position[2] * forces[:, :2] + lever * forces[:, 2:3]) / (
        mg - forces[:, 2:3]
    )
    return ContactForceResult(
        formulation=formulation,
        forces=forces,
        surface_forces=surface,
        s_z=s_z,
        zmp_shift=zmp_shift,
        feasible=feasible,
        step_costs=step_costs,
        cost=cost,
        feasible_cost=feasible_cost,
        relaxation_force_error_n=float(relaxation),
        solver_status=tuple(status),
    )
