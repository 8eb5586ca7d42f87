"""The contact-location MIQP as data and as a Drake ``MathematicalProgram``.

:func:`miqp_data` turns the planning data (candidates, the Delta Z trajectory,
the CoM plan, mass, kappa, QP1 or QP2 with its slack bound, the reachability
mask and the per-candidate N_D) into :class:`MiqpData`: the hull form of the
MIQP as stacked matrices. :func:`build_program` turns that data into a
``MathematicalProgram``; the ``branch_and_bound`` and ``gurobi`` back ends both
start from the same :class:`MiqpData`.

Variables, in program order: ``b`` (N_c, one per candidate) then ``x``
(N_c K nv): per candidate i and step k the block ``x_ik``, nv = 1 for QP1
(``f_z``) and nv = 5 for QP2 (``f_z, S_x, S_y, W_x, W_y``, with W the
McCormick stand-in for ``S_z f_z``). The world force of candidate i at step k
is ``f_ik = M_ik x_ik + e_ik b_i`` (eq. 8 with Delta Z, or Delta Z + S_z for
QP2; ``e_ik = (o_x, o_y, 0)``).

Hull form: every constraint of candidate i is homogenized by ``b_i``, so
``b_i = 0`` forces ``x_i = 0`` and ``b_i = 1`` leaves candidate i's own
problem. Per block (all rows ``<= 0`` unless said):

- friction pyramid in the surface frame, ``P_i f_ik <= rhs_i b_i`` (six rows:
  ``+-f_b - mu f_n``, ``+-f_t - mu f_n``, ``f_n - f_n_max b``, ``-f_n``);
- hull box ``x_lo_i b_i <= x_ik <= x_hi_i b_i``, from the data alone: f_z in
  the range of the world-z force over the pyramid (``f_n_max``, mu and the
  frame), capped by the foot-load cap ``(1 - margin) m g``; ``|S_z| <= s``;
  ``|W| <= s max(|f_z_lo|, |f_z_hi|)``;
- QP2 only: the four McCormick rows per axis of ``W = S_z f_z`` over that box;
- steps before the hand arrives (k < N_D[i]): ``f_ik = 0`` (three equality
  rows; for QP1 this admits b_i = 1 only where Delta Z is zero, for QP2 only
  where the zero force lands the ZMP within the slack box);
- unreachable candidates: ``b_i = 0``.

One-hot row ``sum_i b_i = 1``. Cost ``sum_ik f_ik^T R_i diag(1, 1, kappa)
R_i^T f_ik``, one Hessian block per candidate over ``(x_i, b_i)``.

Everything is assembled with numpy broadcasting into one sparse constraint
matrix and N_c cost blocks; :func:`build_program` then needs one
``AddLinearConstraint`` call with the stacked sparse matrix, one for the
one-hot row, one bounding box and N_c ``AddQuadraticCost`` calls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse

from drake_handmpc.contact_force import (
    FOOT_LOAD_MARGIN,
    force_line,
    mccormick_rows,
    vertical_force_bounds,
)
from drake_handmpc.lipm import GRAVITY


@dataclass(frozen=True)
class MiqpData:
    """The hull-form MIQP of one planning call as stacked arrays.

    Fields (N = candidates, K = steps, nv = variables per block):
        formulation: "qp1" or "qp2". N, K, nv: sizes.
        M: (N, K, 3, nv) force map; e: (N, K, 3) force offset in N (per unit b).
        hessians: (N, K nv + 1, K nv + 1) cost Hessian of candidate i over
            (x_i, b_i): the cost is ``0.5 z_i^T H_i z_i`` in N^2.
        allowed: (N,) bool, False where the data fix b_i = 0 (unreachable).
        early: (N, K) bool, the steps before the hand arrives.
        rotations, mu, max_normal_force: the candidates' cone data (for checks).
        block_rows: rows per (candidate, step) block (hull rows only).
        kappa: the cost weight. f_z_cap: the foot-load cap on f_z in N.
        local: (N, K, r, nv + 1) the hull rows of every block over (x_ik, b_i), with
            bounds local_lower, local_upper (r,); early_rows: (N, K, 3, nv + 1) the
            rows of ``f_ik = M x + e b`` (zero on the early steps).
        force_rows, force_upper: QP2 only, (N, K, 11, 3) and (N, K, 11): the
            McCormick leaf projected onto the force, ``force_rows f <= force_upper``
            (pyramid, foot-load cap, and ``|f_xy - a f_z - o| <= (s / p_z)(m g - f_z)``,
            the exact image of the slack box with its McCormick rows at b = 1).
        a, o: (N, K, 2) eq. 8 slope and offset (N); p_z: (N,) contact heights in m;
        mg: m g in N (for the exact slack of a QP2 force).
        weights: (N, 3, 3) ``R diag(1, 1, kappa) R^T``, the cost of a world force.
    """

    formulation: str
    N: int
    K: int
    nv: int
    M: np.ndarray
    e: np.ndarray
    hessians: np.ndarray
    allowed: np.ndarray
    early: np.ndarray
    rotations: np.ndarray
    mu: np.ndarray
    max_normal_force: np.ndarray
    block_rows: int
    kappa: float
    f_z_cap: float
    local: np.ndarray
    local_lower: np.ndarray
    local_upper: np.ndarray
    early_rows: np.ndarray
    force_rows: np.ndarray | None
    force_upper: np.ndarray | None
    a: np.ndarray
    o: np.ndarray
    p_z: np.ndarray
    mg: float
    weights: np.ndarray

    def exact_slack(self, i: int, forces: np.ndarray) -> np.ndarray:
        """(K, 2) m: the slack S* that eq. 8 needs for candidate i's (K, 3) forces.

        ``f_xy = a f_z + o + S* (m g - f_z) / p_z``, so
        ``S* = p_z (f_xy - a f_z - o) / (m g - f_z)`` (zeros for QP1).
        """
        if self.formulation == "qp1":
            return np.zeros((self.K, 2))
        f_z = forces[:, 2:3]
        return self.p_z[i] * (forces[:, :2] - self.a[i] * f_z - self.o[i]) / (self.mg - f_z)


def miqp_data(arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable,
              reach_steps) -> MiqpData:
    """The hull-form MIQP of :mod:`~drake_handmpc.contact_planner.program` from the data.

    Args:
        arrays: :class:`~drake_handmpc.contacts.CandidateArrays` (N >= 1).
        delta (K, 2) m, com (K, 3) m, cdd (K, 2) m/s^2: validated trajectory.
        mass kg, kappa (> 0), formulation "qp1"/"qp2", slack m (QP2's |S_z| bound).
        reachable: (N,) bool or None. reach_steps: (N,) int N_D or None.
    """
    N, K = len(arrays), delta.shape[0]
    nv = 1 if formulation == "qp1" else 5
    mg = mass * GRAVITY
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * mg
    a, o = force_line(arrays.positions, delta, com, cdd, mass)  # (N, K, 2) each
    p_z = arrays.positions[:, 2]
    M = np.zeros((N, K, 3, nv))
    M[:, :, 0, 0], M[:, :, 1, 0], M[:, :, 2, 0] = a[..., 0], a[..., 1], 1.0
    if nv == 5:
        M[:, :, 0, 1] = M[:, :, 1, 2] = (mg / p_z)[:, None]
        M[:, :, 0, 3] = M[:, :, 1, 4] = (-1.0 / p_z)[:, None]
    e = np.zeros((N, K, 3))
    e[..., :2] = o
    f_z_lo, f_z_hi = vertical_force_bounds(arrays.rotations, arrays.mu,
                                           arrays.max_normal_force, f_z_cap)
    # Hull box from the data: (N, nv) lower and upper per unit b.
    x_lo = np.zeros((N, nv))
    x_hi = np.zeros((N, nv))
    x_lo[:, 0], x_hi[:, 0] = f_z_lo, f_z_hi
    if nv == 5:
        w = slack * np.maximum(np.abs(f_z_lo), np.abs(f_z_hi))
        x_lo[:, 1:3], x_hi[:, 1:3] = -slack, slack
        x_lo[:, 3:5], x_hi[:, 3:5] = -w[:, None], w[:, None]

    # Local rows of every block over (x_ik (nv), b_i): L (N, K, r, nv + 1), row bounds.
    P, rhs = arrays.pyramid_rows, arrays.pyramid_rhs  # (N, 6, 3), (N, 6)
    pyramid = np.concatenate([
        np.einsum("nrj,nkjv->nkrv", P, M),
        (np.einsum("nrj,nkj->nkr", P, e) - rhs[:, None, :])[..., None],
    ], axis=-1)  # (N, K, 6, nv + 1): P (M x + e b) - rhs b <= 0
    eye = np.broadcast_to(np.eye(nv), (N, K, nv, nv))
    box_upper = np.concatenate([eye, -np.broadcast_to(x_hi[:, None, :, None], (N, K, nv, 1))],
                               axis=-1)  # x - x_hi b <= 0
    box_lower = np.concatenate([eye, -np.broadcast_to(x_lo[:, None, :, None], (N, K, nv, 1))],
                               axis=-1)  # x - x_lo b >= 0
    local = [pyramid, box_upper, box_lower]
    upper_local = [np.zeros(6), np.zeros(nv), np.full(nv, np.inf)]
    lower_local = [np.full(6, -np.inf), np.full(nv, -np.inf), np.zeros(nv)]
    if nv == 5:
        mc = np.empty((N, 8, 6))
        for i in range(N):  # N small calls on 8x5 matrices: the McCormick rows per candidate
            rows, bound = mccormick_rows(slack, f_z_lo[i], f_z_hi[i])
            mc[i, :, :5], mc[i, :, 5] = rows, -bound
        local.append(np.broadcast_to(mc[:, None], (N, K, 8, 6)))
        upper_local.append(np.zeros(8))
        lower_local.append(np.full(8, -np.inf))
    L = np.concatenate(local, axis=2)
    r = L.shape[2]
    early = np.zeros((N, K), dtype=bool)
    if reach_steps is not None:
        early = np.arange(K)[None, :] < np.asarray(reach_steps)[:, None]

    force_rows = force_upper = None
    if nv == 5:
        # The McCormick envelope of W = S_z f_z over the box is the hull of its four
        # corners; under u = m g S_z - W it is |u| <= s (m g - f_z) at fixed f_z, so the
        # leaf's feasible forces are these linear rows in f alone (see contact_force).
        width_z = (slack / p_z)[:, None]  # (N, 1)
        room = (slack * mg / p_z)[:, None]
        force_rows = np.zeros((N, K, 11, 3))
        force_upper = np.zeros((N, K, 11))
        force_rows[:, :, :6] = P[:, None]
        force_upper[:, :, :6] = rhs[:, None]
        force_rows[:, :, 6, 2] = 1.0
        force_upper[:, :, 6] = f_z_cap
        for row, (axis, sign) in enumerate(((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))):
            force_rows[:, :, 7 + row, axis] = sign
            force_rows[:, :, 7 + row, 2] = -sign * a[..., axis] + width_z
            force_upper[:, :, 7 + row] = sign * o[..., axis] + room

    # Cost blocks: f^T Q f with Q = R diag(1, 1, kappa) R^T, over (x_ik, b_i).
    Q = np.einsum("nij,j,nlj->nil", arrays.rotations, np.array([1.0, 1.0, kappa]),
                  arrays.rotations)
    Mh = np.concatenate([M, e[..., None]], axis=-1)  # (N, K, 3, nv + 1)
    C = 2.0 * np.einsum("nkiv,nij,nkjw->nkvw", Mh, Q, Mh)  # (N, K, nv + 1, nv + 1)
    width = K * nv
    H = np.zeros((N, width + 1, width + 1))
    idx = np.arange(K)[:, None] * nv + np.arange(nv)[None, :]  # (K, nv)
    H[:, idx[:, :, None], idx[:, None, :]] = C[:, :, :nv, :nv]
    H[:, idx, width] = C[:, :, :nv, nv]
    H[:, width, idx] = C[:, :, nv, :nv]
    H[:, width, width] = C[:, :, nv, nv].sum(axis=1)

    allowed = np.ones(N, dtype=bool) if reachable is None else np.asarray(reachable, bool).copy()
    data_out = MiqpData(
        formulation=formulation, N=N, K=K, nv=nv, M=M, e=e, hessians=H, allowed=allowed,
        early=early, rotations=arrays.rotations, mu=arrays.mu,
        max_normal_force=arrays.max_normal_force,
        block_rows=r, kappa=float(kappa), f_z_cap=float(f_z_cap), local=L,
        local_lower=np.concatenate(lower_local), local_upper=np.concatenate(upper_local),
        early_rows=np.concatenate([M, e[..., None]], axis=-1), force_rows=force_rows,
        force_upper=force_upper, a=a, o=o, p_z=p_z, mg=mg, weights=Q,
    )
    return data_out


@dataclass(frozen=True)
class BuiltProgram:
    """A MathematicalProgram built from :class:`MiqpData` and its variable handles."""

    prog: object  # pydrake.solvers.MathematicalProgram
    b: np.ndarray  # (N,) decision variables
    x: np.ndarray  # (N K nv,) decision variables
    b_bounds: object  # the BoundingBoxConstraint binding on b
    candidates: np.ndarray  # (n,) which candidates' blocks the program holds


def build_program(data: MiqpData, *, binary: bool = True, one_hot: bool = True,
                  objective: str = "cost", candidates=None, b_lower=None,
                  b_upper=None) -> BuiltProgram:
    """The MIQP (or one of its relaxations) as a Drake ``MathematicalProgram``.

    Args:
        data: :class:`MiqpData`.
        binary: b as binary variables (the MIQP) or continuous in [0, 1] (a node).
        one_hot: add ``sum b = 1``.
        objective: "cost" (the MIQP cost) or "feasibility" (minimize
            ``sum (1 - b_i)^2``: with no one-hot row its optimum is b_i = 1
            exactly where candidate i's own problem is feasible, 0 elsewhere).
        candidates: indices whose blocks the program holds (default all); the
            others are left out entirely.
        b_lower, b_upper: (n,) bounds on b of those candidates (default 0 and
            1, 0 where not ``allowed``).
    Returns:
        :class:`BuiltProgram`, variables ordered as in ``data`` restricted to
        ``candidates``.
    """
    from pydrake.solvers import MathematicalProgram

    N, K, nv = data.N, data.K, data.nv
    chosen = np.arange(N) if candidates is None else np.asarray(candidates, dtype=int)
    n = chosen.size
    A, lower, upper = stacked_rows(data, chosen)
    prog = MathematicalProgram()
    b = prog.NewBinaryVariables(n, "b") if binary else prog.NewContinuousVariables(n, "b")
    x = prog.NewContinuousVariables(n * K * nv, "x")
    z = np.concatenate([b, x])
    prog.AddLinearConstraint(A, lower, upper, z)
    if one_hot:
        prog.AddLinearEqualityConstraint(np.ones((1, n)), np.ones(1), b)
    lo = np.zeros(n) if b_lower is None else np.asarray(b_lower, float)
    hi = data.allowed[chosen].astype(float) if b_upper is None else np.asarray(b_upper, float)
    bounds = prog.AddBoundingBoxConstraint(lo, hi, b)
    if objective == "cost":
        width = K * nv
        for j, i in enumerate(chosen):
            variables = np.concatenate([x[j * width:(j + 1) * width], [b[j]]])
            prog.AddQuadraticCost(data.hessians[i], np.zeros(width + 1), variables,
                                  is_convex=True)
    elif objective == "feasibility":
        # sum (1 - b_i)^2: OSQP needs a quadratic term; same optimum as maximizing sum b.
        prog.AddQuadraticCost(2.0 * np.eye(n), -2.0 * np.ones(n), float(n), b, is_convex=True)
    else:
        raise ValueError(f"objective={objective!r} must be 'cost' or 'feasibility'")
    return BuiltProgram(prog, b, x, bounds, chosen)


@dataclass(frozen=True)
class LeafArrays:
    """Every candidate's leaf QP as dense arrays of one shape, for programs built once.

    Fields: A (N, rows, width), lower and upper (N, rows), hessian (N, width,
    width), linear (N, width), constant (N,): leaf i is ``min 0.5 x^T H x +
    linear^T x + constant`` subject to ``lower <= A x <= upper``. The three
    rows ``f = 0`` of every step are present in every leaf, with infinite
    bounds after the hand arrives, so that all leaves share one shape.
    """

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    hessian: np.ndarray
    linear: np.ndarray
    constant: np.ndarray


def leaf_arrays(data: MiqpData, candidates) -> LeafArrays:
    """The leaves of ``candidates`` (indices; see :func:`build_leaf_program`), stacked."""
    chosen = np.atleast_1d(np.asarray(candidates, dtype=int))
    N, K, nv = chosen.size, data.K, data.nv
    early = np.repeat(data.early[chosen, :, None], 3, axis=2)  # (N, K, 3)
    free = np.where(early, 0.0, np.inf)
    if data.formulation == "qp2":
        values = np.concatenate([data.force_rows[chosen],
                                 np.broadcast_to(np.eye(3), (N, K, 3, 3))], axis=2)
        lower = np.concatenate([np.full((N, K, 11), -np.inf), -free], axis=2)
        upper = np.concatenate([data.force_upper[chosen], free], axis=2)
        width = 3 * K
        hessian = np.zeros((N, K, 3, K, 3))
        steps = np.arange(K)
        hessian[:, steps, :, steps, :] = 2.0 * data.weights[chosen][None]  # (K, N, 3, 3)
        hessian = hessian.reshape(N, width, width)
        linear, constant = np.zeros((N, width)), np.zeros(N)
        cols = 3
    else:
        L, E = data.local[chosen], data.early_rows[chosen]  # (N, K, 6 + 2 nv, nv + 1), (.., 3, ..)
        values = np.concatenate([L[:, :, :6 + nv, :nv], E[..., :nv]], axis=2)
        # Row bounds at b = 1: pyramid (-inf, -L_b], box [x_lo, x_hi], early [-e, -e].
        lower = np.concatenate([np.full((N, K, 6), -np.inf), -L[:, :, 6 + nv:, nv],
                                np.where(early, -E[..., nv], -np.inf)], axis=2)
        upper = np.concatenate([-L[:, :, :6 + nv, nv], np.where(early, -E[..., nv], np.inf)],
                               axis=2)
        width = K * nv
        H = data.hessians[chosen]
        hessian, linear, constant = H[:, :width, :width], H[:, :width, width], \
            0.5 * H[:, width, width]
        cols = nv
    R = values.shape[2]
    A = np.zeros((N, K, R, K, cols))
    steps = np.arange(K)
    A[:, steps, :, steps, :] = values.transpose(1, 0, 2, 3)  # block diagonal over steps
    return LeafArrays(A.reshape(N, K * R, K * cols), lower.reshape(N, K * R),
                      upper.reshape(N, K * R), np.ascontiguousarray(hessian),
                      np.ascontiguousarray(linear), constant)


class LeafProgram:
    """One MathematicalProgram for the leaves of one planning call, rebuilt by coefficients.

    ``set_leaf(i)`` swaps in leaf i's matrices (``UpdateCoefficients``), so a
    call builds one program and its variables however many leaves it solves,
    and holds one leaf's matrices at a time.
    """

    def __init__(self, data: MiqpData, candidates=None):
        from pydrake.solvers import MathematicalProgram

        self._data = data
        chosen = np.arange(data.N) if candidates is None else np.asarray(candidates, int)
        leaf = leaf_arrays(data, chosen[:1])
        # All leaves in one numpy pass when they are small (about 4 MB), else one at a time.
        self._stack = None
        if chosen.size * leaf.A.size <= 500_000:
            self._stack = leaf_arrays(data, chosen)
            self._position = {int(i): j for j, i in enumerate(chosen)}
        self.prog = MathematicalProgram()
        self.x = self.prog.NewContinuousVariables(leaf.A.shape[2], "x")
        self._constraint = self.prog.AddLinearConstraint(
            leaf.A[0], leaf.lower[0], leaf.upper[0], self.x).evaluator()
        self._cost = self.prog.AddQuadraticCost(
            leaf.hessian[0], leaf.linear[0], float(leaf.constant[0]), self.x,
            is_convex=True).evaluator()

    def set_leaf(self, i: int):
        if self._stack is not None and i in self._position:
            leaf, j = self._stack, self._position[i]
        else:
            leaf, j = leaf_arrays(self._data, i), 0
        self._constraint.UpdateCoefficients(leaf.A[j], leaf.lower[j], leaf.upper[j])
        self._cost.UpdateCoefficients(leaf.hessian[j], leaf.linear[j], float(leaf.constant[j]),
                                      is_convex=True)
        return self.prog


def build_leaf_program(data: MiqpData, i: int):
    """Candidate i's own QP (the MIQP's leaf b_i = 1, every other b = 0).

    QP2's leaf is posed over the forces with :attr:`MiqpData.force_rows` (its
    exact projection: OSQP needs 75-100 iterations there against 900 to more
    than 40000 on the slack-and-McCormick form, whose Hessian is singular in
    S_z and W); QP1's over x_i: per step the pyramid rows at b_i = 1 (the b
    column moves into the row bounds), the hull box as one two-sided row, and
    three rows ``f = M x + e`` fixed to zero before the hand arrives (free
    after). The cost is candidate i's block, ``sum_k f^T R diag(1, 1, kappa)
    R^T f``. Returns (prog, x).
    """
    program = LeafProgram(data)
    return program.set_leaf(i), program.x


def leaf_forces(data: MiqpData, i: int, z: np.ndarray) -> np.ndarray:
    """(K, 3) world forces in N of a solution z of :func:`build_leaf_program` (data, i)."""
    if data.formulation == "qp2":
        return z.reshape(data.K, 3).copy()
    return np.einsum("kjv,kv->kj", data.M[i], z.reshape(data.K, data.nv)) + data.e[i]


def stacked_rows(data: MiqpData, candidates=None):
    """Every constraint row of the hull form as one sparse matrix over z = (b, x).

    Args:
        data: :class:`MiqpData`. candidates: indices to include (default all);
            z then holds their b and x only, in that order.
    Returns:
        (A csc (rows, n + n K nv), lower (rows,), upper (rows,)).
    """
    N, K, nv, r = data.N, data.K, data.nv, data.block_rows
    chosen = np.arange(N) if candidates is None else np.asarray(candidates, dtype=int)
    n = chosen.size
    L = data.local[chosen]  # (n, K, r, nv + 1)
    block = np.arange(n * K).reshape(n, K)
    x_cols = n + block[:, :, None] * nv + np.arange(nv)[None, None, :]  # (n, K, nv)
    b_cols = np.broadcast_to(np.arange(n)[:, None, None], (n, K, 1))
    cols = np.concatenate([x_cols, b_cols], axis=-1)  # (n, K, nv + 1)
    rows = np.broadcast_to(block[:, :, None, None] * r + np.arange(r)[None, None, :, None],
                           L.shape)
    values = [L.ravel()]
    row_parts = [rows.ravel()]
    col_parts = [np.broadcast_to(cols[:, :, None, :], L.shape).ravel()]
    lower = [np.tile(data.local_lower, n * K)]
    upper = [np.tile(data.local_upper, n * K)]
    ei, ek = np.nonzero(data.early[chosen])
    if ei.size:
        # f_ik = M x + e b = 0 before the hand arrives: three equality rows per early step.
        E = data.early_rows[chosen[ei], ek]  # (count, 3, nv + 1)
        e_rows = n * K * r + np.arange(ei.size)[:, None, None] * 3 + np.arange(3)[None, :, None]
        values.append(E.ravel())
        row_parts.append(np.broadcast_to(e_rows, E.shape).ravel())
        col_parts.append(np.broadcast_to(cols[ei, ek][:, None, :], E.shape).ravel())
        lower.append(np.zeros(3 * ei.size))
        upper.append(np.zeros(3 * ei.size))
    values = np.concatenate(values)
    keep = values != 0.0
    lower, upper = np.concatenate(lower), np.concatenate(upper)
    A = scipy.sparse.csc_matrix(
        (values[keep], (np.concatenate(row_parts)[keep], np.concatenate(col_parts)[keep])),
        shape=(lower.size, n + n * K * nv))
    return A, lower, upper


def variable_count(N: int, K: int, formulation: str) -> int:
    """Variables of the hull-form MIQP: N binaries plus nv continuous per candidate and step."""
    return N + N * K * (1 if formulation == "qp1" else 5)
