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

from dataclasses import dataclass, replace

import numpy as np

from drake_handmpc.contact_force import (
    FOOT_LOAD_MARGIN,
    force_line,
    qp1_world_kernel,
    solve_qp2_force_space,
)
from drake_handmpc.core.lipm import GRAVITY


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
                 steps, *, f_z_cap: float | None = None) -> ExactTables:
    """Every candidate's exact per-step solution (see the module docstring).

    ``f_z_cap``: the largest upward hand force, N (default: the foot-load cap
    ``(1 - FOOT_LOAD_MARGIN) m g``; :func:`infeasibility_reasons` lifts it)."""
    N, K = len(arrays), delta.shape[0]
    if f_z_cap is None:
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


UNLIMITED_N = 1e12
"""A force bound that binds nothing, N (the relaxed problems of :func:`infeasibility_reasons`)."""


def _steps_text(steps) -> str:
    steps = [int(k) for k in steps]
    shown = ", ".join(str(k) for k in steps[:4]) + (", ..." if len(steps) > 4 else "")
    return f"step{'s' if len(steps) > 1 else ''} {shown}"


def infeasibility_reasons(arrays, delta, com, cdd, mass, kappa, formulation, slack,
                          reachable, steps, tables: ExactTables) -> dict[str, str]:
    """Why each candidate that ``tables`` finds infeasible cannot be chosen, by name.

    The checks, in order, each on the steps the previous ones leave:

    - ``out of reach``: ``reachable`` is False for it;
    - ``reach time``: a step before the hand arrives (k < N_D) already needs a force;
    - ``force limit``: a step is feasible once ``max_normal_force`` is lifted;
    - ``foot load``: a step is feasible once the foot-load cap on the upward force
      (the feet keep ``FOOT_LOAD_MARGIN`` of the weight) is lifted too;
    - ``friction cone``: the rest: no force on the eq. 8 line (QP1; within the slack box
      for QP2) lies in the friction pyramid, whatever its magnitude.

    Each reason names the first steps (0-based, the Delta Z samples) where it holds.
    Feasible candidates are left out.
    """
    N = len(arrays)
    unlimited_rhs = arrays.pyramid_rhs.copy()
    unlimited_rhs[:, 4] = UNLIMITED_N
    unlimited = replace(arrays, max_normal_force=np.full(N, UNLIMITED_N),
                        pyramid_rhs=unlimited_rhs)
    no_limit = exact_tables(unlimited, delta, com, cdd, mass, kappa, formulation, slack,
                            None, None)
    no_cap = exact_tables(unlimited, delta, com, cdd, mass, kappa, formulation, slack,
                          None, None, f_z_cap=UNLIMITED_N)
    reasons = {}
    for i, name in enumerate(arrays.names):
        parts = []
        if reachable is not None and not reachable[i]:
            parts.append("out of reach (arm length from the shoulder)")
        failing = ~tables.feasible[i]
        if tables.early is not None and np.any(failing & tables.early[i]):
            parts.append(f"reach time: {_steps_text(np.flatnonzero(failing & tables.early[i]))} "
                         f"need a force before the hand arrives at step {int(steps[i])}")
            failing = failing & ~tables.early[i]
        limited = failing & no_limit.feasible[i]
        if np.any(limited):
            parts.append(f"force limit: {_steps_text(np.flatnonzero(limited))} need a normal "
                         f"force above its max_normal_force {arrays.max_normal_force[i]:g} N")
        capped = failing & ~no_limit.feasible[i] & no_cap.feasible[i]
        if np.any(capped):
            parts.append(f"foot load: {_steps_text(np.flatnonzero(capped))} need the hand to "
                         f"lift more than {1.0 - FOOT_LOAD_MARGIN:.0%} of the weight")
        cone = failing & ~no_cap.feasible[i]
        if np.any(cone):
            parts.append(f"friction cone: {_steps_text(np.flatnonzero(cone))} need a force "
                         f"outside its friction pyramid (mu {arrays.mu[i]:g})")
        if parts:
            reasons[name] = "; ".join(parts)
    return reasons
