"""The contact-location MIQP of the paper's Sec. IV-D and its solver back ends.

One binary ``b_i`` per candidate with ``sum_i b_i = 1``; the chosen candidate
must apply, at every step k of the Delta Z trajectory, a force inside its
friction pyramid that produces the shift (QP1) or a shift within the slack box
(QP2); the cost sums ``f_b^2 + f_t^2 + kappa f_n^2`` over the steps.

Back ends of :func:`plan_contact`:

- ``enumerate``: with ``sum b = 1`` and no coupling across steps the MIQP is
  the best of N_c problems, each separable per step. QP1 steps are clamped
  1-D quadratics solved in closed form for all candidates and steps at once
  (:func:`drake_handmpc.contact_force.qp1_closed_form`); QP2 steps go through
  the exact force-space enumeration. Exact, and the reference for the others.
- ``branch_and_bound``: the MIQP as a Drake ``MathematicalProgram`` in the hull
  form (every constraint of candidate i homogenized by b_i, and
  ``lo_ik b_i <= f_z_ik <= hi_ik b_i`` with [lo, hi] the step's feasible f_z
  interval), solved by ``MixedIntegerBranchAndBound`` over OSQP. Its known
  traps are handled: a RuntimeError from a node, an "Unknown"
  result or inexact binaries lead to rounding, a re-solve of the chosen
  candidate's continuous QP, and, if that is not feasible, a fall back to
  ``enumerate``; ``status`` says which path produced the answer.
- ``gurobi``: the same MIQP in gurobipy when it imports. The size-limited
  PyPI license refuses models over 200 variables with a quadratic term; such
  instances return ``status = "skipped: license size"`` and no choice.

Whatever the back end, the returned forces and cost come from the exact
per-candidate solve of the chosen candidate, so they are always cone-feasible
and finite. ``candidate_costs`` is always the exact per-candidate cost vector
(computed after the back end has chosen, outside ``solve_time_s`` for the
non-enumerate back ends).

For a 10 Hz planner: pass :class:`~drake_handmpc.contacts.CandidateArrays`
(stack once with :func:`~drake_handmpc.contacts.stack_candidates`) to skip
restacking, and the reachability mask and N_D steps from
:mod:`drake_handmpc.contacts`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.contact_force import (
    FOOT_LOAD_MARGIN,
    FORMULATIONS,
    force_line,
    mccormick_rows,
    qp1_world_kernel,
    solve_qp2_force_space,
    validate_trajectory,
    vertical_force_bounds,
)
from drake_handmpc.contacts import CandidateArrays, friction_pyramid, stack_candidates
from drake_handmpc.errors import ConfigError
from drake_handmpc.lipm import GRAVITY
from drake_handmpc.validation import (
    require_nonnegative,
    require_nonnegative_int,
    require_positive,
    require_positive_int,
)

METHODS = ("enumerate", "branch_and_bound", "gurobi")
GUROBI_SIZE_LIMIT = 200
"""Variables the size-limited gurobipy license accepts once the model has a quadratic term."""

BINARY_TOLERANCE = 1e-3
"""A branch-and-bound binary within this of 0 or 1 counts as integral."""


@dataclass
class ContactPlannerConfig:
    """Settings of the Stage-2 hand-contact planner (Algorithm 1 of the paper)."""

    kappa: float = 1.0  # weight of f_n^2 in the cost, dimensionless (> 0)
    formulation: str = "qp1"  # "qp1" (exact shift) or "qp2" (slack box)
    method: str = "enumerate"  # back end of plan_contact, one of METHODS
    zmp_slack_bound: float = 0.02  # QP2's |S_z| bound, in m
    arm_length: float = 0.75  # reach from the shoulder point, in m
    hand_speed: float = 1.0  # average hand speed while reaching, in m/s
    reach_delay: float = 0.1  # fixed overhead added to distance / speed, in s
    slack_trigger_threshold: float = 1e-3  # max |S| of the Stage-1 slack that triggers, in m
    release_threshold: float = 1e-4  # max |S| below which the hand releases, in m
    max_branch_and_bound_nodes: int = 1000  # node limit of Drake's branch and bound
    random_seed: int = 0

    def validate(self) -> ContactPlannerConfig:
        """Raises ConfigError naming the field and value; returns self."""
        require_positive("contact_planner.kappa", self.kappa)
        if self.formulation not in FORMULATIONS:
            raise ConfigError(
                f"contact_planner.formulation={self.formulation!r} must be one of {FORMULATIONS}"
            )
        if self.method not in METHODS:
            raise ConfigError(f"contact_planner.method={self.method!r} must be one of {METHODS}")
        require_nonnegative("contact_planner.zmp_slack_bound", self.zmp_slack_bound)
        require_positive("contact_planner.arm_length", self.arm_length)
        require_positive("contact_planner.hand_speed", self.hand_speed)
        require_nonnegative("contact_planner.reach_delay", self.reach_delay)
        require_positive("contact_planner.slack_trigger_threshold", self.slack_trigger_threshold)
        require_nonnegative("contact_planner.release_threshold", self.release_threshold)
        if self.release_threshold > self.slack_trigger_threshold:
            raise ConfigError(
                f"contact_planner.release_threshold={self.release_threshold!r} must be <= "
                f"slack_trigger_threshold={self.slack_trigger_threshold!r}"
            )
        require_positive_int(
            "contact_planner.max_branch_and_bound_nodes", self.max_branch_and_bound_nodes
        )
        require_nonnegative_int("contact_planner.random_seed", self.random_seed)
        return self


@dataclass(frozen=True)
class ContactPlan:
    """The planner's answer.

    Fields:
        index: chosen candidate (None when no candidate is feasible; see reason).
        name: its name ("" when None).
        forces: (K, 3) world-frame force on the robot in N (zeros when None).
        s_z: (K, 2) QP2 slack in m (the exact S* of the chosen forces; zeros for QP1).
        cost: N^2, inf when index is None.
        candidate_costs: (N_c,) exact cost of each candidate, inf where
            infeasible or unreachable.
        method: the back end asked for.
        status: what happened ("exact", "bnb_optimal", "bnb_rounded",
            "fallback_enumerate: ...", "skipped: license size", ...).
        reason: why index is None ("" otherwise).
        solve_time_s: wall time of the back end's choice and the final polish, s.
        backend_cost: the objective the back end reported, N^2 (nan-free: inf if none).
    """

    index: int | None
    name: str
    forces: np.ndarray
    s_z: np.ndarray
    cost: float
    candidate_costs: np.ndarray
    method: str
    status: str
    reason: str
    solve_time_s: float
    backend_cost: float = float("inf")
    details: dict = field(default_factory=dict)


@dataclass(frozen=True)
class _Exact:
    """Per-candidate, per-step exact solution (the enumerate back end's tables).

    QP1 keeps only f_z and the line (a, o); forces are formed for the chosen
    candidate alone (cheaper than forming all N x K of them).
    """

    feasible: np.ndarray  # (N, K)
    step_costs: np.ndarray  # (N, K) N^2, inf where infeasible
    costs: np.ndarray  # (N,) N^2
    early: np.ndarray | None  # (N, K) steps before the hand arrives (zero force)
    a: np.ndarray  # (N, K, 2) eq. 8 slope
    o: np.ndarray  # (N, K, 2) eq. 8 offset, N
    f_z: np.ndarray | None = None  # (N, K) QP1 only
    lower: np.ndarray | None = None  # (N, K) QP1's feasible f_z interval, N
    upper: np.ndarray | None = None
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

    def interval(self, index: int, step: int) -> tuple[float, float]:
        """QP1's feasible f_z interval [lo, hi] in N ([0, 0] where infeasible)."""
        if not self.feasible[index, step]:
            return 0.0, 0.0
        lo = float(self.lower[index, step])
        return lo, max(float(self.upper[index, step]), lo)


def _exact_tables(arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable, steps):
    N, K = len(arrays), delta.shape[0]
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * mass * GRAVITY
    a, o = force_line(arrays.positions, delta, com, cdd, mass)
    extra = {}
    if formulation == "qp1":
        f_z, feasible, step_costs, lower, upper = qp1_world_kernel(
            arrays.pyramid_rows, arrays.pyramid_rhs, arrays.normals, a, o, kappa, f_z_cap
        )
        extra = {"f_z": f_z, "lower": lower, "upper": upper}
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
    return _Exact(feasible, step_costs, costs, early, a, o, **extra), a, o


def _validate_masks(N, reachable, reach_steps):
    if reachable is not None:
        reachable = np.asarray(reachable)
        if reachable.shape != (N,) or reachable.dtype != bool:
            raise ConfigError(f"reachable has shape {reachable.shape}, expected ({N},) bool")
    if reach_steps is not None:
        reach_steps = np.asarray(reach_steps)
        if reach_steps.shape != (N,) or not np.issubdtype(reach_steps.dtype, np.integer):
            raise ConfigError(f"reach_steps has shape {reach_steps.shape}, expected ({N},) int")
        if np.any(reach_steps < 0):
            raise ConfigError(f"reach_steps={reach_steps.tolist()!r} must be >= 0")
    return reachable, reach_steps


def _no_choice(K, costs, method, status, reason, elapsed) -> ContactPlan:
    return ContactPlan(
        index=None, name="", forces=np.zeros((K, 3)), s_z=np.zeros((K, 2)), cost=float("inf"),
        candidate_costs=costs, method=method, status=status, reason=reason, solve_time_s=elapsed,
    )


def _reason_none(N, reachable, exact) -> str:
    if N == 0:
        return "no candidates"
    if reachable is not None and not np.any(reachable):
        return "no candidate is reachable"
    return "no candidate is feasible at every step (friction cone, force limit or reach time)"


def plan_contact(
    candidates,
    delta_zmp,
    com_position,
    com_acceleration,
    *,
    mass: float,
    kappa: float,
    formulation: str = "qp1",
    method: str = "enumerate",
    zmp_slack_bound: float = 0.02,
    reachable=None,
    reach_steps=None,
    max_branch_and_bound_nodes: int = 1000,
) -> ContactPlan:
    """Chooses the hand contact and its force trajectory (the paper's MIQP).

    Args:
        candidates: sequence of ContactCandidate, or CandidateArrays.
        delta_zmp: (K, 2) requested ZMP shift in m.
        com_position: (K, 3) CoM plan in m. com_acceleration: (K, 2) in m/s^2.
        mass: robot mass in kg. kappa: weight of f_n^2 (> 0).
        formulation: "qp1" or "qp2". method: one of :data:`METHODS`.
        zmp_slack_bound: QP2's |S_z| bound in m.
        reachable: optional (N_c,) bool; False candidates are never chosen.
        reach_steps: optional (N_c,) int N_D; candidate i can push only from
            step N_D[i] on (earlier steps must need no force).
        max_branch_and_bound_nodes: node limit for ``branch_and_bound``.
    Returns:
        :class:`ContactPlan`; index None with a reason when nothing is feasible.
    """
    start = time.perf_counter()
    arrays = stack_candidates(candidates)
    delta, com, cdd = validate_trajectory(delta_zmp, com_position, com_acceleration)
    mass = require_positive("mass", mass)
    kappa = require_positive("kappa", kappa)
    if formulation not in FORMULATIONS:
        raise ConfigError(f"formulation={formulation!r} must be one of {FORMULATIONS}")
    if method not in METHODS:
        raise ConfigError(f"method={method!r} must be one of {METHODS}")
    slack = require_nonnegative("zmp_slack_bound", zmp_slack_bound)
    N, K = len(arrays), delta.shape[0]
    reachable, reach_steps = _validate_masks(N, reachable, reach_steps)
    if N == 0:
        return _no_choice(K, np.zeros(0), method, "exact", "no candidates",
                          time.perf_counter() - start)
    if method == "enumerate":
        exact, _, _ = _exact_tables(
            arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable, reach_steps
        )
        return _answer(arrays, exact, int(np.argmin(exact.costs)), method, "exact",
                       time.perf_counter() - start, float(np.min(exact.costs)), reachable)
    # The other back ends build the MIQP; the exact tables serve as its hull bounds,
    # the final polish of the chosen candidate and the reported candidate_costs.
    if method == "branch_and_bound":
        return _branch_and_bound(arrays, delta, com, cdd, mass, kappa, formulation, slack,
                                 reachable, reach_steps, max_branch_and_bound_nodes)
    return _gurobi(arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable,
                   reach_steps)


def _answer(arrays, exact, index, method, status, elapsed, backend_cost, reachable,
            details=None) -> ContactPlan:
    K = exact.feasible.shape[1]
    if index is None or not np.isfinite(exact.costs[index]):
        reason = _reason_none(len(arrays), reachable, exact)
        return ContactPlan(
            index=None, name="", forces=np.zeros((K, 3)), s_z=np.zeros((K, 2)),
            cost=float("inf"), candidate_costs=exact.costs, method=method, status=status,
            reason=reason, solve_time_s=elapsed, backend_cost=backend_cost,
            details=details or {},
        )
    return ContactPlan(
        index=int(index), name=arrays.names[index], forces=exact.forces_of(index),
        s_z=exact.s_z_of(index), cost=float(exact.costs[index]),
        candidate_costs=exact.costs, method=method, status=status, reason="",
        solve_time_s=elapsed,
        backend_cost=float(backend_cost) if np.isfinite(backend_cost) else float("inf"),
        details=details or {},
    )


# --- the MIQP in matrix form, shared by branch_and_bound and gurobi ---------------------------


@dataclass(frozen=True)
class _Block:
    """One (candidate, step): force f = M x + e b; G x + g b <= 0; x_lo b <= x <= x_hi b."""

    M: np.ndarray  # (3, nv)
    e: np.ndarray  # (3,)
    G: np.ndarray  # (r, nv)
    g: np.ndarray  # (r,)
    x_lo: np.ndarray  # (nv,)
    x_hi: np.ndarray  # (nv,)


def _miqp_blocks(arrays, delta, com, cdd, mass, kappa, formulation, slack, a, o, exact):
    """The hull-form blocks of every candidate and step, and the per-block cost weight."""
    mg = mass * GRAVITY
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * mg
    lo_all, hi_all = vertical_force_bounds(
        arrays.rotations, arrays.mu, arrays.max_normal_force, f_z_cap
    )
    blocks = []
    for i in range(len(arrays)):
        R = arrays.rotations[i]
        A_cone, b_cone = friction_pyramid(arrays.mu[i], arrays.max_normal_force[i])
        p_z = arrays.positions[i, 2]
        lo, hi = lo_all[i], hi_all[i]
        row = []
        for k in range(delta.shape[0]):
            e = np.array([o[i, k, 0], o[i, k, 1], 0.0])
            if formulation == "qp1":
                M = np.array([[a[i, k, 0]], [a[i, k, 1]], [1.0]])
                # Hull bounds: the exact f_z interval of the step, a point when the
                # exact solution is the only feasible one, [0, 0] when infeasible.
                lo_ik, hi_ik = exact.interval(i, k)
                x_lo = np.array([lo_ik])
                x_hi = np.array([hi_ik])
                extra_G = np.zeros((0, 1))
                extra_g = np.zeros(0)
            else:
                M = np.zeros((3, 5))
                M[0, 0], M[1, 0], M[2, 0] = a[i, k, 0], a[i, k, 1], 1.0
                M[0, 1] = M[1, 2] = mg / p_z
                M[0, 3] = M[1, 4] = -1.0 / p_z
                w = slack * max(abs(lo), abs(hi))
                x_lo = np.array([lo, -slack, -slack, -w, -w])
                x_hi = np.array([hi, slack, slack, w, w])
                extra_G, mc_upper = mccormick_rows(slack, lo, hi)
                extra_g = -mc_upper
            cone_G = A_cone @ R.T @ M
            cone_g = A_cone @ R.T @ e - b_cone
            G = np.vstack([cone_G, extra_G])
            g = np.concatenate([cone_g, extra_g])
            row.append(_Block(M, e, G, g, x_lo, x_hi))
        blocks.append(row)
    return blocks


def _blocks_and_exact(arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable,
                      reach_steps):
    exact, a, o = _exact_tables(
        arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable, reach_steps
    )
    blocks = _miqp_blocks(arrays, delta, com, cdd, mass, kappa, formulation, slack, a, o, exact)
    # Presolve the binaries that cannot be 1: unreachable, or a step with no force.
    allowed = np.isfinite(exact.costs)
    return exact, blocks, allowed


def _early_steps(reach_steps, N, K):
    if reach_steps is None:
        return np.zeros((N, K), dtype=bool)
    return np.arange(K)[None, :] < reach_steps[:, None]


def _branch_and_bound(arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable,
                      reach_steps, max_nodes) -> ContactPlan:
    from pydrake.solvers import (
        MathematicalProgram,
        MixedIntegerBranchAndBound,
        OsqpSolver,
        SolutionResult,
    )

    start = time.perf_counter()
    N, K = len(arrays), delta.shape[0]
    exact, blocks, allowed = _blocks_and_exact(
        arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable, reach_steps
    )
    early = _early_steps(reach_steps, N, K)
    weights = np.diag([1.0, 1.0, kappa])
    prog = MathematicalProgram()
    b = prog.NewBinaryVariables(N, "b")
    prog.AddLinearEqualityConstraint(np.ones((1, N)), np.ones(1), b)
    if not np.any(allowed):
        return _answer(arrays, exact, None, "branch_and_bound", "exact: nothing allowed",
                       time.perf_counter() - start, float("inf"), reachable)
    for i in range(N):
        if not allowed[i]:
            prog.AddBoundingBoxConstraint(0.0, 0.0, b[i])
            continue
        Q_world = arrays.rotations[i] @ weights @ arrays.rotations[i].T
        for k in range(K):
            block = blocks[i][k]
            nv = block.M.shape[1]
            x = prog.NewContinuousVariables(nv, f"x_{i}_{k}")
            variables = np.concatenate([x, [b[i]]])
            if early[i, k]:
                prog.AddLinearEqualityConstraint(np.eye(nv), np.zeros(nv), x)
                continue
            Mh = np.column_stack([block.M, block.e])  # f = Mh [x; b]
            prog.AddQuadraticCost(2.0 * Mh.T @ Q_world @ Mh, np.zeros(nv + 1), variables,
                                  is_convex=True)
            A = np.vstack([
                np.column_stack([block.G, block.g]),
                np.column_stack([np.eye(nv), -block.x_hi]),
                np.column_stack([-np.eye(nv), block.x_lo]),
            ])
            prog.AddLinearConstraint(A, np.full(A.shape[0], -np.inf), np.zeros(A.shape[0]),
                                     variables)
    options = MixedIntegerBranchAndBound.Options()
    options.max_explored_nodes = int(max_nodes)
    details = {}
    index = None
    status = ""
    backend_cost = float("inf")
    try:
        bnb = MixedIntegerBranchAndBound(prog, OsqpSolver().id(), options)
        result = bnb.Solve()
        details["solution_result"] = str(result)
        if result == SolutionResult.kSolutionFound:
            values = np.asarray(bnb.GetSolution(b), dtype=float)
            backend_cost = float(bnb.GetOptimalCost())
            if not np.all(np.isfinite(values)):
                status = "bnb_nonfinite"
            else:
                index = int(np.argmax(values))
                integral = np.all(np.minimum(np.abs(values), np.abs(values - 1.0))
                                  <= BINARY_TOLERANCE)
                status = "bnb_optimal" if integral else "bnb_rounded"
        else:
            status = f"bnb_{result}"
    except RuntimeError as error:  # a node at OSQP's iteration limit, or "Unknown result"
        status = f"bnb_raised: {str(error).splitlines()[0][:120]}"
    # Recover: re-solve the chosen candidate's continuous QP exactly (the exact tables);
    # fall back to enumerate when there is no choice or the choice is infeasible.
    if index is None or not np.isfinite(exact.costs[index]):
        best = int(np.argmin(exact.costs))
        fallback = f"fallback_enumerate: {status or 'no choice'}"
        return _answer(arrays, exact, best, "branch_and_bound", fallback,
                       time.perf_counter() - start, backend_cost, reachable, details)
    return _answer(arrays, exact, index, "branch_and_bound", status,
                   time.perf_counter() - start, backend_cost, reachable, details)


def _dense_miqp(arrays, blocks, allowed, early, kappa):
    """The hull-form MIQP as dense matrices over z = [b (N), x of every used block].

    Returns (Q, A, lower, upper, binary): cost z^T Q z, rows A z <= 0, bounds
    on z, and the binary mask. Disallowed candidates get no block variables
    (their b is fixed to 0); steps before the hand arrives fix x = 0.
    """
    N = len(arrays)
    weights = np.diag([1.0, 1.0, kappa])
    layout = []  # (i, k, offset)
    count = N
    for i in np.flatnonzero(allowed):
        for k in range(len(blocks[i])):
            layout.append((int(i), k, count))
            count += blocks[i][k].M.shape[1]
    Q = np.zeros((count, count))
    lower = np.full(count, -np.inf)
    upper = np.full(count, np.inf)
    lower[:N], upper[:N] = 0.0, np.where(allowed, 1.0, 0.0)
    binary = np.zeros(count, dtype=bool)
    binary[:N] = True
    rows = []
    for i, k, offset in layout:
        block = blocks[i][k]
        nv = block.M.shape[1]
        index = np.concatenate([np.arange(offset, offset + nv), [i]])
        if early[i, k]:
            lower[offset:offset + nv] = upper[offset:offset + nv] = 0.0
            continue
        Q_world = arrays.rotations[i] @ weights @ arrays.rotations[i].T
        Mh = np.column_stack([block.M, block.e])
        Q[np.ix_(index, index)] += Mh.T @ Q_world @ Mh
        local = np.vstack([
            np.column_stack([block.G, block.g]),
            np.column_stack([np.eye(nv), -block.x_hi]),
            np.column_stack([-np.eye(nv), block.x_lo]),
        ])
        full = np.zeros((local.shape[0], count))
        full[:, index] = local
        rows.append(full)
    A = np.vstack(rows) if rows else np.zeros((0, count))
    return Q, A, lower, upper, binary


def gurobi_available() -> bool:
    """True when gurobipy imports (the PyPI wheel ships a size-limited license)."""
    try:
        import gurobipy  # noqa: F401
    except ImportError:
        return False
    return True


def miqp_variable_count(N: int, K: int, formulation: str) -> int:
    """Variables of the hull-form MIQP: N binaries plus nv continuous per candidate and step."""
    return N + N * K * (1 if formulation == "qp1" else 5)


def _gurobi(arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable,
            reach_steps) -> ContactPlan:
    start = time.perf_counter()
    N, K = len(arrays), delta.shape[0]
    if not gurobi_available():
        exact, _, _ = _exact_tables(
            arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable, reach_steps
        )
        return _no_choice(K, exact.costs, "gurobi", "skipped: gurobipy not installed",
                          "gurobipy not installed", time.perf_counter() - start)
    import gurobipy as gp

    exact, blocks, allowed = _blocks_and_exact(
        arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable, reach_steps
    )
    if miqp_variable_count(N, K, formulation) > GUROBI_SIZE_LIMIT:
        return _no_choice(K, exact.costs, "gurobi", "skipped: license size",
                          f"{miqp_variable_count(N, K, formulation)} variables exceed the "
                          f"size-limited license's {GUROBI_SIZE_LIMIT}",
                          time.perf_counter() - start)
    if not np.any(allowed):
        return _answer(arrays, exact, None, "gurobi", "exact: nothing allowed",
                       time.perf_counter() - start, float("inf"), reachable)
    early = _early_steps(reach_steps, N, K)
    try:
        with gp.Env(empty=True) as env:
            env.setParam("OutputFlag", 0)
            env.start()
            Q, A, lower, upper, binary = _dense_miqp(arrays, blocks, allowed, early, kappa)
            with gp.Model(env=env) as model:
                vtype = np.where(binary, gp.GRB.BINARY, gp.GRB.CONTINUOUS)
                z = model.addMVar(len(lower), lb=lower, ub=upper, vtype=vtype)
                model.addMConstr(A, z, "<", np.zeros(A.shape[0]))
                one = np.zeros((1, len(lower)))
                one[0, :N] = 1.0
                model.addMConstr(one, z, "=", np.ones(1))
                model.setMObjective(Q, None, 0.0, sense=gp.GRB.MINIMIZE)
                b = z[:N]
                model.optimize()
                details = {"gurobi_runtime_s": float(model.Runtime),
                           "gurobi_status": int(model.Status)}
                if model.Status == gp.GRB.OPTIMAL:
                    values = b.X
                    index = int(np.argmax(values))
                    backend_cost = float(model.ObjVal)
                    status = "gurobi_optimal"
                else:
                    index, backend_cost = None, float("inf")
                    status = f"gurobi_status_{model.Status}"
    except gp.GurobiError as error:
        message = str(error)
        if "size-limited" in message or "Model too large" in message:
            return _no_choice(K, exact.costs, "gurobi", "skipped: license size", message,
                              time.perf_counter() - start)
        return _answer(arrays, exact, int(np.argmin(exact.costs)), "gurobi",
                       f"fallback_enumerate: {message[:120]}", time.perf_counter() - start,
                       float("inf"), reachable)
    if index is None or not np.isfinite(exact.costs[index]):
        return _answer(arrays, exact, int(np.argmin(exact.costs)), "gurobi",
                       f"fallback_enumerate: {status}", time.perf_counter() - start,
                       backend_cost, reachable, details)
    return _answer(arrays, exact, index, "gurobi", status, time.perf_counter() - start,
                   backend_cost, reachable, details)


__all__ = [
    "METHODS",
    "CandidateArrays",
    "ContactPlan",
    "ContactPlannerConfig",
    "gurobi_available",
    "miqp_variable_count",
    "plan_contact",
]
