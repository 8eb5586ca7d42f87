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
from drake_handmpc.core.lipm import GRAVITY


@dataclass(frozen=True)
class MiqpData:
    """The hull-form MIQP of one planning call as stacked arrays.

    Fields (N = candidates, K = steps, nv = variables per block). The leaf form,
    always present:
        formulation: "qp1" or "qp2". N, K, nv: sizes.
        allowed: (N,) bool, False where the data fix b_i = 0 (unreachable).
        early: (N, K) bool, the steps before the hand arrives.
        rotations, mu, max_normal_force: the candidates' cone data (for checks).
        kappa: the cost weight. f_z_cap: the foot-load cap on f_z in N.
        force_rows, force_upper: (N, K, r, 3) and (N, K, r): candidate i's rows at
            step k over the world force, ``force_rows f <= force_upper``: the pyramid
            (6), the foot-load cap (1) and, for QP2 (r = 11), ``|f_xy - a f_z - o| <=
            (s / p_z)(m g - f_z)``, the exact image of the slack box with its McCormick
            rows at b = 1.
        a, o: (N, K, 2) eq. 8 slope and offset (N); p_z: (N,) contact heights in m;
        mg: m g in N (for the exact slack of a QP2 force).
        weights: (N, 3, 3) ``R diag(1, 1, kappa) R^T``, the cost of a world force.
    The hull form (None when built with ``hull=False``):
        M: (N, K, 3, nv) force map; e: (N, K, 3) force offset in N (per unit b).
        hessians: (N, K nv + 1, K nv + 1) cost Hessian of candidate i over
            (x_i, b_i): the cost is ``0.5 z_i^T H_i z_i`` in N^2.
        block_rows: rows per (candidate, step) block (hull rows only).
        local: (N, K, r, nv + 1) the hull rows of every block over (x_ik, b_i), with
            bounds local_lower, local_upper (r,); early_rows: (N, K, 3, nv + 1) the
            rows of ``f_ik = M x + e b`` (zero on the early steps).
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
              reach_steps, *, hull: bool = True) -> MiqpData:
    """The contact MIQP of :mod:`~drake_handmpc.contact_planner.program` from the data.

    Args:
        arrays: :class:`~drake_handmpc.core.contacts.CandidateArrays` (N >= 1).
        delta (K, 2) m, com (K, 3) m, cdd (K, 2) m/s^2: validated trajectory.
        mass kg, kappa (> 0), formulation "qp1"/"qp2", slack m (QP2's |S_z| bound).
        reachable: (N,) bool or None. reach_steps: (N,) int N_D or None.
        hull: also build the hull form (``M``, ``e``, ``hessians``, ``local``,
            ``early_rows``: what :func:`build_program` and the ``gurobi`` back end
            need). The branch-and-bound needs only the leaf form (the eq. 8 line,
            the force rows and the cost weights) and passes False: at N_c = 40,
            K = 16 the call takes 0.13 ms of CPU time for QP2 (0.07 ms for QP1)
            without the hull form and 3.9 ms (0.8 ms) with it, whose three-operand
            einsums, per-candidate McCormick loop and (N, 5K+1, 5K+1) Hessians
            were the cost (median of 50 calls on one bench-miqp instance).
    """
    N, K = len(arrays), delta.shape[0]
    nv = 1 if formulation == "qp1" else 5
    mg = mass * GRAVITY
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * mg
    a, o = force_line(arrays.positions, delta, com, cdd, mass)  # (N, K, 2) each
    p_z = arrays.positions[:, 2]
    P, rhs = arrays.pyramid_rows, arrays.pyramid_rhs  # (N, 6, 3), (N, 6)
    early = np.zeros((N, K), dtype=bool)
    if reach_steps is not None:
        early = np.arange(K)[None, :] < np.asarray(reach_steps)[:, None]
    allowed = np.ones(N, dtype=bool) if reachable is None else np.asarray(reachable, bool).copy()
    # Cost of a world force: f^T Q f with Q = R diag(1, 1, kappa) R^T = I + (kappa - 1) n n^T.
    normals = arrays.rotations[:, :, 2]
    Q = np.eye(3)[None] + (kappa - 1.0) * normals[:, :, None] * normals[:, None, :]

    # The leaf's rows over the world force, force_rows f <= force_upper: the pyramid,
    # the foot-load cap, and for QP2 the exact image of the slack box with its
    # McCormick rows (|f_xy - a f_z - o| <= (s / p_z)(m g - f_z), see contact_force).
    rows = 7 if nv == 1 else 11
    force_rows = np.zeros((N, K, rows, 3))
    force_upper = np.zeros((N, K, rows))
    force_rows[:, :, :6] = P[:, None]
    force_upper[:, :, :6] = rhs[:, None]
    force_rows[:, :, 6, 2] = 1.0
    force_upper[:, :, 6] = f_z_cap
    if nv == 5:
        width_z = (slack / p_z)[:, None]  # (N, 1)
        room = (slack * mg / p_z)[:, None]
        for row, (axis, sign) in enumerate(((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))):
            force_rows[:, :, 7 + row, axis] = sign
            force_rows[:, :, 7 + row, 2] = -sign * a[..., axis] + width_z
            force_upper[:, :, 7 + row] = sign * o[..., axis] + room
    common = dict(
        formulation=formulation, N=N, K=K, nv=nv, allowed=allowed, early=early,
        rotations=arrays.rotations, mu=arrays.mu, max_normal_force=arrays.max_normal_force,
        kappa=float(kappa), f_z_cap=float(f_z_cap), force_rows=force_rows,
        force_upper=force_upper, a=a, o=o, p_z=p_z, mg=mg, weights=Q,
    )
    if not hull:
        return MiqpData(M=None, e=None, hessians=None, block_rows=0, local=None,
                        local_lower=None, local_upper=None, early_rows=None, **common)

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
            rows_i, bound = mccormick_rows(slack, f_z_lo[i], f_z_hi[i])
            mc[i, :, :5], mc[i, :, 5] = rows_i, -bound
        local.append(np.broadcast_to(mc[:, None], (N, K, 8, 6)))
        upper_local.append(np.zeros(8))
        lower_local.append(np.full(8, -np.inf))
    L = np.concatenate(local, axis=2)

    # Cost blocks: f^T Q f over (x_ik, b_i).
    Mh = np.concatenate([M, e[..., None]], axis=-1)  # (N, K, 3, nv + 1)
    C = 2.0 * np.einsum("nkiv,nij,nkjw->nkvw", Mh, Q, Mh)  # (N, K, nv + 1, nv + 1)
    width = K * nv
    H = np.zeros((N, width + 1, width + 1))
    idx = np.arange(K)[:, None] * nv + np.arange(nv)[None, :]  # (K, nv)
    H[:, idx[:, :, None], idx[:, None, :]] = C[:, :, :nv, :nv]
    H[:, idx, width] = C[:, :, :nv, nv]
    H[:, width, idx] = C[:, :, nv, :nv]
    H[:, width, width] = C[:, :, nv, nv].sum(axis=1)
    return MiqpData(
        M=M, e=e, hessians=H, block_rows=L.shape[2], local=L,
        local_lower=np.concatenate(lower_local), local_upper=np.concatenate(upper_local),
        early_rows=Mh, **common,
    )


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


class LeafProgram:
    """One ``MathematicalProgram`` for the leaves of one (formulation, K), updated per leaf.

    Leaf i (the MIQP at ``b_i = 1``, every other b = 0) is posed over the
    force itself, step by step: QP1 over ``f_z`` (K variables; the force is
    ``f = d f_z + e`` on eq. 8's line, d = (a_x, a_y, 1), e = (o_x, o_y, 0)),
    QP2 over the world force f (3 K variables). Per step the rows are
    :attr:`MiqpData.force_rows` (pyramid, foot-load cap and, for QP2, the
    exact image of the slack box with its McCormick rows: OSQP needs 75-100
    iterations there against 900 to more than 40000 on the slack-and-McCormick
    form, whose Hessian is singular in S_z and W) and three rows ``f = 0``,
    bounded to zero before the hand arrives and free after, so that every leaf
    has one shape. The cost is ``sum_k f_k^T Q_i f_k`` with
    ``Q_i = R_i diag(1, 1, kappa) R_i^T``.

    ``set_leaf(data, i)`` swaps leaf i's coefficients in
    (``UpdateCoefficients``, the constraint matrix as a sparse matrix of a
    fixed block-diagonal pattern); the program, its variables and its bindings
    are built once.
    """

    def __init__(self, formulation: str, K: int):
        from pydrake.solvers import MathematicalProgram

        self.formulation, self.K = formulation, K
        self.cols = 1 if formulation == "qp1" else 3  # variables per step
        self.rows = (7 if formulation == "qp1" else 11) + 3  # rows per step
        width, height = K * self.cols, K * self.rows
        # Column-major pattern: the column of (step k, variable j) holds the rows of step k.
        column_step = np.repeat(np.arange(K), self.cols)
        self._indices = (column_step[:, None] * self.rows + np.arange(self.rows)).ravel()
        self._indptr = np.arange(width + 1) * self.rows
        self._shape = (height, width)
        self.prog = MathematicalProgram()
        self.x = self.prog.NewContinuousVariables(width, "x")
        self._constraint = self.prog.AddLinearConstraint(
            np.zeros((height, width)), np.full(height, -np.inf), np.full(height, np.inf),
            self.x).evaluator()
        self._cost = self.prog.AddQuadraticCost(
            np.eye(width), np.zeros(width), 0.0, self.x, is_convex=True).evaluator()
        self._blocks = np.zeros((K, 3, K, 3))
        # One sparse matrix of the fixed pattern whose values are overwritten per leaf.
        self._A = scipy.sparse.csc_matrix(
            (np.zeros(self._indices.size), self._indices, self._indptr), shape=self._shape)
        self._steps = np.arange(K)

    def set_leaf(self, data: MiqpData, i: int):
        """Leaf i of ``data`` (same formulation and K) in the program; returns the program."""
        K = self.K
        rows, upper = data.force_rows[i], data.force_upper[i]  # (K, r, 3), (K, r)
        early = np.repeat(data.early[i][:, None], 3, axis=1)  # (K, 3)
        if self.formulation == "qp1":
            d = np.column_stack([data.a[i], np.ones(K)])  # (K, 3)
            e = np.column_stack([data.o[i], np.zeros(K)])
            values = np.concatenate([np.einsum("krj,kj->kr", rows, d), d], axis=1)  # (K, r+3)
            fixed = np.where(early, -e, np.nan)
            row_upper = upper - np.einsum("krj,kj->kr", rows, e)
            Q = data.weights[i]
            quadratic = np.einsum("ki,ij,kj->k", d, Q, d)
            linear = np.einsum("ki,ij,kj->k", d, Q, e)
            constant = float(np.einsum("ki,ij,kj->", e, Q, e))
            hessian = np.diag(2.0 * quadratic)
            gradient = 2.0 * linear
        else:
            # (K, 3 columns, r + 3 rows): column j of step k is rows[:, j] then the unit row.
            values = np.concatenate([rows.transpose(0, 2, 1),
                                     np.broadcast_to(np.eye(3), (K, 3, 3))], axis=2)
            fixed = np.where(early, 0.0, np.nan)
            row_upper = upper
            blocks = self._blocks
            blocks[self._steps, :, self._steps, :] = 2.0 * data.weights[i]
            hessian = blocks.reshape(3 * K, 3 * K)
            gradient, constant = np.zeros(3 * K), 0.0
        lower = np.concatenate([np.full(rows.shape[:2], -np.inf),
                                np.where(np.isnan(fixed), -np.inf, fixed)], axis=1)
        upper_all = np.concatenate([row_upper, np.where(np.isnan(fixed), np.inf, fixed)], axis=1)
        self._A.data[:] = values.ravel()
        self._constraint.UpdateCoefficients(self._A, lower.ravel(), upper_all.ravel())
        self._cost.UpdateCoefficients(hessian, gradient, constant, is_convex=True)
        return self.prog


def build_leaf_program(data: MiqpData, i: int):
    """Candidate i's own QP (see :class:`LeafProgram`) in a new program. Returns (prog, x)."""
    program = LeafProgram(data.formulation, data.K)
    return program.set_leaf(data, i), program.x


def leaf_forces(data: MiqpData, i: int, z: np.ndarray) -> np.ndarray:
    """(K, 3) world forces in N of a solution z of leaf i's :class:`LeafProgram`."""
    if data.formulation == "qp2":
        return z.reshape(data.K, 3).copy()
    f_z = z.reshape(data.K)
    return np.column_stack([data.a[i] * f_z[:, None] + data.o[i], f_z])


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
