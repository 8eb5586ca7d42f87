"""The ``enumerate`` back end: the MIQP as the best of N_c separable problems, solved exactly.

With ``sum b = 1`` and no coupling across steps the MIQP is the best of N_c
problems, each separable per step. QP1 steps are clamped 1-D quadratics solved
in closed form for all candidates and steps at once
(:func:`drake_handmpc.contact_force.qp1_world_kernel`); QP2 steps go through
the exact force-space enumeration
(:func:`drake_handmpc.contact_force.solve_qp2_force_space`). Exact, and the
reference the other back ends are tested against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_handmpc.contact_force import (
    FOOT_LOAD_MARGIN,
    force_line,
    qp1_world_kernel,
    solve_qp2_force_space,
)
from drake_handmpc.lipm import GRAVITY


@dataclass(frozen=True)
class ExactTables:
    """Per-candidate, per-step exact solution.

    QP1 keeps only f_z and the line (a, o); forces are formed for the chosen
    candidate alone (cheaper than forming all N x K of them).
    """

    feasible: np.ndarray  # (N, K)
    step_costs: np.ndarray  # (N, K) N^2, inf where infeasible
    costs: np.ndarray  # (N,) N^2, inf where infeasible or unreachable
    early: np.ndarray | None  # (N, K) steps before the hand arrives (zero force)
    a: np.ndarray  # (N, K, 2) eq. 8 slope
    o: np.ndarray  # (N, K, 2) eq. 8 offset, N
    f_z: np.ndarray | None = None  # (N, K) QP1 only
    qp2_forces: np.ndarray | None = None  # (N, K, 3) QP2 only
    qp2_s_z: np.ndarray | None = None  # (N, K, 2) QP2 only

    def forces_of(self, index: int) -> np.ndarray:
        if self.qp2_forces is not None:
            forces = self.qp2_forces[index].copy()
        else:
            f_z = self.f_z[index]
            forces = np.column_stack([self.a[index] * f_z[:, None] + self.o[index], f_z])
        forces[~self.feasible[index]] = 0.0
        if self.early is not None:
            forces[self.early[index]] = 0.0
        return forces

    def s_z_of(self, index: int) -> np.ndarray:
        K = self.feasible.shape[1]
        if self.qp2_s_z is None:
            return np.zeros((K, 2))
        s_z = self.qp2_s_z[index].copy()
        s_z[~self.feasible[index]] = 0.0
        if self.early is not None:
            s_z[self.early[index]] = 0.0
        return s_z


def exact_tables(arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable,
                 steps) -> ExactTables:
    """Every candidate's exact per-step solution (see the module docstring)."""
    N, K = len(arrays), delta.shape[0]
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * mass * GRAVITY
    a, o = force_line(arrays.positions, delta, com, cdd, mass)
    extra = {}
    if formulation == "qp1":
        f_z, feasible, step_costs, _, _ = qp1_world_kernel(
            arrays.pyramid_rows, arrays.pyramid_rhs, arrays.normals, a, o, kappa, f_z_cap
        )
        extra = {"f_z": f_z}
    else:
        forces, feasible, step_costs, s_z = solve_qp2_force_space(
            np.repeat(arrays.rotations, K, axis=0),
            np.repeat(arrays.mu, K),
            np.repeat(arrays.max_normal_force, K),
            a.reshape(-1, 2),
            o.reshape(-1, 2),
            np.repeat(arrays.positions[:, 2], K),
            mass, kappa, slack, f_z_cap,
        )
        feasible = feasible.reshape(N, K)
        step_costs = step_costs.reshape(N, K)
        extra = {"qp2_forces": forces.reshape(N, K, 3), "qp2_s_z": s_z.reshape(N, K, 2)}
    early = None
    if steps is not None:
        # Before the hand arrives (k < N_D) the force must be zero: feasible only
        # where zero force already meets the step's ZMP requirement.
        threshold = 0.0 if formulation == "qp1" else slack
        needs_force = np.any(np.abs(delta) > threshold, axis=1)  # (K,)
        early = np.arange(K)[None, :] < steps[:, None]
        feasible = np.where(early, ~needs_force[None, :], feasible)
        step_costs = np.where(early, np.where(feasible, 0.0, np.inf), step_costs)
    costs = step_costs.sum(axis=1)
    if reachable is not None:
        costs = np.where(reachable, costs, np.inf)
    return ExactTables(feasible, step_costs, costs, early, a, o, **extra)
