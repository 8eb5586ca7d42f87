"""A branch-and-bound of our own for the contact MIQP, every node an OSQP QP through Drake.

The tree: the one-hot binary is branched on which candidate, so the root has
N_c children and each child ``b_i = 1`` is a leaf, candidate i's own QP
(:class:`~drake_handmpc.contact_planner.program.LeafProgram`). Search:

1. A lower bound on every leaf at once (:func:`leaf_bounds`, one numpy pass
   over all candidates and steps). Each bound is the optimum of a relaxation
   of the leaf (a problem whose feasible set contains the leaf's), so it is at
   most the leaf's optimum; an infinite bound means that relaxation is
   infeasible, which proves the leaf infeasible without a solve.
2. Best first: the leaves in increasing bound; each is solved (below) unless
   its bound reaches the incumbent, ``bound >= incumbent - (PRUNE_RTOL
   incumbent + PRUNE_ATOL_N2)``, which prunes it and every leaf after it.
   With a valid bound the answer is therefore the exhaustive search's optimum
   to ``PRUNE_RTOL`` relative (plus the solves' own accuracy).
3. ``exhaustive=True`` solves every allowed leaf, whatever its bound (tests,
   and a caller that needs every cost); ``solve_leaves`` names leaves that are
   solved whatever their bound (a re-planner's current candidate).

Every leaf is solved on one ``MathematicalProgram`` per (formulation, K),
built once per process and updated per leaf (``UpdateCoefficients``), by
Drake's ``OsqpSolver`` (polished). A leaf OSQP proves infeasible costs inf;
a leaf whose answer is not a success, not finite, or leaves a pyramid row
violated by more than :data:`CONE_TOLERANCE_N` is solved again with
:data:`TIGHT_SETTINGS`; one that still fails keeps cost nan and is counted
(``failures``, status ``bnb_unsolved``), never replaced by another method.
The answer (index, forces, ``s_z``, cost) is the best solved leaf's own
solve. Nothing here calls the enumeration or the closed-form force solvers.

The bounds. Leaves are separable by step, so a bound is a sum over steps of
per-step relaxations:

- ``single_row`` (both formulations): per step the best single-row
  relaxation, ``max_j min { f^T Q f : g_j^T f <= h_j }``. For QP1 the force
  lies on eq. 8's line ``f = d f_z + e``, every row is a half-line in f_z and
  the best single row is the unconstrained minimiser clamped to the tighter
  side; the pair of rows that cross (largest lower end above smallest upper
  end by more than 1e-9 N) is a two-row relaxation with no feasible point,
  so the bound is inf. For QP2 the single row's value is
  ``max(0, -h_j)^2 / (g_j^T Q^-1 g_j)`` (the Q-metric projection of the
  origin onto the half-space).
- ``dual`` (QP2): the Lagrangian dual value ``-f^T Q f - lambda^T h`` at
  ``f = -Q^-1 G^T lambda / 2`` of multipliers ``lambda >= 0`` from
  :data:`DUAL_SWEEPS` sweeps of exact coordinate ascent (Hildreth's method)
  started at zero; weak duality makes it a bound for any ``lambda >= 0``,
  and the bound taken is the larger of it and ``single_row``.
- ``unconstrained``: every inequality dropped (QP1: the unconstrained minimum
  along the line; QP2: zero).

In every bound a step before the hand arrives is kept exact: the leaf forces
``f = 0`` there, which is infeasible (inf) where the zero force violates a
row (QP1: Delta Z not zero; QP2: Delta Z outside the slack box).

Chosen per formulation (:data:`BOUNDS`), measured with ``drake-handmpc
bench-miqp --bounds --instances 200`` (200 seeded bench-miqp instances with a
feasible candidate at N_c = 40, K = 16, on the shared 2-core machine; leaves
solved best-first: median / p90 / max of 40; the bound's CPU time for all 40
leaves, median; every answer equal to enumerate's to 1e-6):

==============  ===============  ===============  ====================
bound           QP1 leaves       QP2 leaves       bound (QP1 / QP2)
==============  ===============  ===============  ====================
unconstrained   2 / 9 / 40       40 / 40 / 40     0.095 / 0.033 ms
single_row      1 / 1 / 1        1 / 2 / 4        0.285 / 0.336 ms
dual                             1 / 1 / 1        2.629 ms (QP2)
==============  ===============  ===============  ====================

``single_row`` for both. For QP1 it equals the leaf's optimum on every
feasible leaf (a 1-D convex quadratic over an interval is minimised at the
clamp of its unconstrained minimiser to the binding end), so best-first solves
one leaf and prunes the rest, and its two-row check proves every infeasible
QP1 leaf infeasible. For QP2 it leaves a few leaves unpruned (the pyramid and
the slack box couple), but the dual sweeps that close the gap (2.6 ms) cost
more than the one to three leaf solves they save (a whole one-leaf QP1 plan
takes 0.84 ms at N_c = 5, K = 4 in ``bench-miqp``); a QP2 leaf infeasible
only through that coupling is proved infeasible by OSQP when its turn comes.

OSQP settings: eps_abs = eps_rel = 1e-6 with polishing. On 60 QP1 instances
the worst relative cost difference to enumerate was 1.1e-9 at 1e-4, 3.4e-11
at 1e-5 and 6.6e-14 at 1e-6, at the same wall time (the per-solve overhead
dominates), so the tightest of the three.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import sys
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.contact_planner.program import LeafProgram, MiqpData, leaf_forces

CONE_TOLERANCE_N = 1e-7
"""Largest pyramid-row violation in N accepted in a returned force (tighter solve otherwise)."""

PRUNE_RTOL = 1e-9
"""A leaf is pruned when its bound >= incumbent - (PRUNE_RTOL incumbent + PRUNE_ATOL_N2)."""
PRUNE_ATOL_N2 = 1e-12
INTERVAL_TOLERANCE_N = 1e-9
"""QP1: a step's f_z interval is empty (bound inf) when its ends cross by more than this, N."""

BOUND_KINDS = ("unconstrained", "single_row", "dual")
BOUNDS = {"qp1": "single_row", "qp2": "single_row"}
"""The bound each formulation uses, chosen by measurement (see the module docstring)."""
DUAL_SWEEPS = 4
"""Coordinate-ascent sweeps over the rows of every QP2 step for the ``dual`` bound."""

# OSQP settings, first try then the tighter re-solve (see the module docstring).
DEFAULT_SETTINGS = {"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iter": 4000, "polishing": 1,
                    "polish_refine_iter": 5, "verbose": 0}
TIGHT_SETTINGS = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 40000, "polishing": 1,
                  "polish_refine_iter": 20, "verbose": 0, "adaptive_rho_interval": 25,
                  "check_termination": 25}


@dataclass
class BranchAndBoundResult:
    """What the branch-and-bound found, every number from its own solves.

    Fields:
        index: chosen candidate or None. forces: (K, 3) N. s_z: (K, 2) m.
        cost: N^2 (inf when None). candidate_costs: (N,) N^2: the cost of each
            solved leaf, inf where the leaf is proven infeasible (by its bound
            or by OSQP) or the candidate unreachable, nan where the leaf was
            pruned, not reached (node limit) or unsolved.
        status: "bnb_optimal", or what went wrong ("bnb_node_limit", "bnb_unsolved: ...").
        nodes: OSQP solves. retries: solves repeated with the tighter settings.
        failures: leaves still unsolved after the tighter settings.
        details: ``bound`` (its kind), ``bounds`` (N,) N^2 (inf where unreachable),
            ``solved`` (leaves sent to OSQP), ``pruned``, ``proved_infeasible``
            (by the bound) counts.
    """

    index: int | None
    forces: np.ndarray
    s_z: np.ndarray
    cost: float
    candidate_costs: np.ndarray
    status: str
    nodes: int = 0
    retries: int = 0
    failures: int = 0
    details: dict = field(default_factory=dict)


_PRIMAL_INFEASIBLE = 3  # OSQP's status values
_INFEASIBLE = (3, 4)  # primal infeasible, and primal infeasible inaccurate


class _NodeLimit(Exception):
    pass


class _Solver:
    """Counts nodes and solves one leaf with given settings; never raises on a failed solve."""

    def __init__(self, max_nodes: int):
        self._solver, self.options = _osqp()
        self.max_nodes = max_nodes
        self.nodes = 0
        self.retries = 0
        self.failures = 0

    def solve(self, prog, attempt: int):
        """(z or None, OSQP status or None): z only for a successful, finite solve."""
        if self.nodes >= self.max_nodes:
            raise _NodeLimit
        self.nodes += 1
        self.retries += attempt > 0
        try:
            result = self._solver.Solve(prog, None, self.options[attempt])
        except (RuntimeError, ValueError):  # judged as unsolved by the caller, never raised
            return None, None
        status = int(result.get_solver_details().status_val)
        z = np.asarray(result.get_x_val(), dtype=float)
        if result.is_success() and np.all(np.isfinite(z)):
            return z, status
        return None, status


@functools.lru_cache(maxsize=1)
def _osqp():
    """Drake's OsqpSolver and the two SolverOptions, made once (about 0.3 ms of SetOption
    calls a plan otherwise; nothing mutates them after)."""
    from pydrake.solvers import OsqpSolver, SolverOptions

    solver = OsqpSolver()
    options = []
    for settings in (DEFAULT_SETTINGS, TIGHT_SETTINGS):
        option = SolverOptions()
        for key, value in settings.items():
            option.SetOption(solver.id(), key, value)
        options.append(option)
    return solver, tuple(options)


@functools.lru_cache(maxsize=32)
def _leaf_program(formulation: str, K: int) -> LeafProgram:
    """The one leaf program per (formulation, K), built on first use and reused by every
    call (its coefficients are overwritten per leaf; not for concurrent threads)."""
    return LeafProgram(formulation, K)


# --- bounds --------------------------------------------------------------------------------


def leaf_bounds(data: MiqpData, kind: str | None = None) -> np.ndarray:
    """(N,) N^2: a lower bound on every leaf's optimum (inf: the leaf is infeasible).

    Args:
        data: :class:`MiqpData` (the leaf form suffices).
        kind: one of :data:`BOUND_KINDS` (default :data:`BOUNDS` of the formulation).
    Returns:
        The sum over steps of the per-step relaxation's optimum, inf where the
        candidate is not allowed (see the module docstring).
    """
    kind = BOUNDS[data.formulation] if kind is None else kind
    if kind not in BOUND_KINDS or (kind == "dual" and data.formulation != "qp2"):
        raise ValueError(f"bound kind={kind!r} is not one of {BOUND_KINDS} for "
                         f"{data.formulation}")
    if data.formulation == "qp1":
        steps = _qp1_step_bounds(data, kind)
    else:
        steps = _qp2_step_bounds(data, kind)
    # Before the hand arrives the leaf holds f = 0: feasible iff the zero force meets every
    # row (QP1: also on eq. 8's line, f = d f_z + e = 0 needs e = 0), at zero cost.
    zero_ok = np.all(data.force_upper >= 0.0, axis=2)  # (N, K)
    if data.formulation == "qp1":
        zero_ok &= np.all(data.o == 0.0, axis=2)
    steps = np.where(data.early, np.where(zero_ok, 0.0, np.inf), steps)
    bounds = steps.sum(axis=1)
    return np.where(data.allowed, bounds, np.inf)


def _dot3(rows, vector):
    """(..., r) rows . vector for rows (..., r, 3) and vector (..., 3), elementwise (numpy's
    einsum and matmul are several times slower on these short axes)."""
    return (rows[..., 0] * vector[..., None, 0] + rows[..., 1] * vector[..., None, 1]
            + rows[..., 2] * vector[..., None, 2])


def _qp1_step_bounds(data, kind):
    """(N, K): QP1 per-step bounds on the line f = d z + e (z = f_z)."""
    a_x, a_y, o_x, o_y = data.a[..., 0], data.a[..., 1], data.o[..., 0], data.o[..., 1]
    n = data.rotations[:, None, :, 2]  # (N, 1, 3) normals
    extra = data.kappa - 1.0  # Q = I + (kappa - 1) n n^T
    n_d = a_x * n[..., 0] + a_y * n[..., 1] + n[..., 2]
    n_e = o_x * n[..., 0] + o_y * n[..., 1]
    quadratic = a_x * a_x + a_y * a_y + 1.0 + extra * n_d * n_d  # d^T Q d > 0
    linear = a_x * o_x + a_y * o_y + extra * n_d * n_e  # d^T Q e
    constant = o_x * o_x + o_y * o_y + extra * n_e * n_e  # e^T Q e
    z = -linear / quadratic
    if kind == "unconstrained":
        return constant + linear * z
    G = data.force_rows
    q = G[..., 0] * a_x[..., None] + G[..., 1] * a_y[..., None] + G[..., 2]  # rows q z <= r
    r = data.force_upper - G[..., 0] * o_x[..., None] - G[..., 1] * o_y[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = r / q
    upper = np.where(q > 0.0, ratio, np.inf).min(axis=2)
    lower = np.where(q < 0.0, ratio, -np.inf).max(axis=2)
    flat_violated = np.any((q == 0.0) & (r < 0.0), axis=2)  # a row 0 <= r < 0
    empty = flat_violated | (lower > upper + INTERVAL_TOLERANCE_N)
    z = np.minimum(np.maximum(z, lower), upper)
    value = (quadratic * z + 2.0 * linear) * z + constant
    return np.where(empty, np.inf, value)


def _qp2_step_bounds(data, kind):
    """(N, K): QP2 per-step bounds for min f^T Q f s.t. G f <= h."""
    N, K = data.N, data.K
    if kind == "unconstrained":
        return np.zeros((N, K))
    G, h = data.force_rows, data.force_upper  # (N, K, r, 3), (N, K, r)
    n = data.rotations[:, None, :, 2]  # (N, 1, 3)
    shrink = 1.0 / data.kappa - 1.0  # Q^-1 = I + (1 / kappa - 1) n n^T
    n_g = _dot3(G, n)  # (N, K, r)
    norms = np.sum(G * G, axis=3) + shrink * n_g * n_g  # g^T Q^-1 g >= 0
    violation = np.maximum(-h, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        single = np.where(norms > 0.0, violation * violation / norms,
                          np.where(violation > 0.0, np.inf, 0.0))
    best = single.max(axis=2)
    if kind == "single_row":
        return best
    # Hildreth's coordinate ascent on the dual, all steps at once. With f = -Q^-1 G^T l / 2
    # the dual is -f^T Q f - l^T h; the exact maximiser over l_j alone, given the others, is
    # l_j + 2 (g_j^T f - h_j) / (g_j^T Q^-1 g_j), clipped at zero.
    QinvG = G + shrink * n_g[..., None] * n[:, :, None, :]  # (N, K, r, 3)
    Gt = np.ascontiguousarray(np.moveaxis(G, 2, 0))  # (r, N, K, 3)
    QinvGt = np.ascontiguousarray(np.moveaxis(QinvG, 2, 0))
    ht = np.ascontiguousarray(np.moveaxis(h, 2, 0))  # (r, N, K)
    normst = np.moveaxis(norms, 2, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.where(normst > 0.0, 2.0 / normst, 0.0)
    multipliers = np.zeros_like(ht)
    f = np.zeros((N, K, 3))
    for _ in range(DUAL_SWEEPS):
        for j in range(ht.shape[0]):
            residual = np.sum(Gt[j] * f, axis=2) - ht[j]
            new = np.maximum(multipliers[j] + step[j] * residual, 0.0)
            f -= 0.5 * (new - multipliers[j])[..., None] * QinvGt[j]
            multipliers[j] = new
    n_f = np.sum(f * n, axis=2)
    dual = -(np.sum(f * f, axis=2) + (data.kappa - 1.0) * n_f * n_f) - np.sum(
        multipliers * ht, axis=0)
    return np.maximum(best, dual)


# --- search --------------------------------------------------------------------------------


def solve_branch_and_bound(data: MiqpData, max_nodes: int, *, exhaustive: bool = False,
                           solve_leaves=(), bound: str | None = None) -> BranchAndBoundResult:
    """The MIQP of ``data`` by best-first branch-and-bound over the one-hot binary.

    Args:
        data: :class:`MiqpData` (the leaf form suffices).
        max_nodes: OSQP solves allowed (>= 1).
        exhaustive: solve every allowed leaf (no pruning, and leaves with an
            infinite bound solved too).
        solve_leaves: candidate indices whose leaves are solved whatever their bound.
        bound: the bound kind (default :data:`BOUNDS` of the formulation).
    Returns:
        :class:`BranchAndBoundResult` (see the module docstring).
    """
    N, K = data.N, data.K
    kind = BOUNDS[data.formulation] if bound is None else bound
    bounds = leaf_bounds(data, kind)
    costs = np.full(N, np.nan)
    costs[~data.allowed] = np.inf
    proved = data.allowed & np.isinf(bounds)
    if not exhaustive:
        costs[proved] = np.inf
    solver = _Solver(max_nodes)
    forces_all = np.zeros((N, K, 3))
    candidates = np.flatnonzero(data.allowed if exhaustive else data.allowed & ~proved)
    order = candidates[np.argsort(bounds[candidates], kind="stable")]
    forced = {int(i) for i in solve_leaves if 0 <= int(i) < N and data.allowed[int(i)]}
    forced -= {int(i) for i in np.flatnonzero(proved)} if not exhaustive else set()
    status, pruned, solved = "bnb_optimal", 0, 0
    incumbent = np.inf
    program = _leaf_program(data.formulation, K)
    with _quiet_c_stdout():
        try:
            for i in order.tolist():
                # The order is by bound and the incumbent only falls: once one leaf is
                # pruned every later one is, except the leaves asked for by name.
                if (not exhaustive and i not in forced
                        and bounds[i] >= incumbent - (PRUNE_RTOL * incumbent + PRUNE_ATOL_N2)):
                    pruned += 1
                    continue
                solved += 1
                cost = _solve_leaf(data, i, program, solver, costs, forces_all)
                if np.isfinite(cost):
                    incumbent = min(incumbent, cost)
        except _NodeLimit:
            status = "bnb_node_limit"
    if solver.failures and status == "bnb_optimal":
        status = f"bnb_unsolved: {solver.failures} leaf QP(s) OSQP did not solve"
    details = {"nodes": solver.nodes, "retries": solver.retries, "failures": solver.failures,
               "bound": kind, "bounds": bounds, "solved": solved, "pruned": pruned,
               "proved_infeasible": int(np.sum(proved))}
    finite = np.where(np.isfinite(costs), costs, np.inf)
    if not np.any(np.isfinite(finite)):
        return BranchAndBoundResult(None, np.zeros((K, 3)), np.zeros((K, 2)), float("inf"),
                                    costs, status, solver.nodes, solver.retries,
                                    solver.failures, details)
    index = int(np.argmin(finite))
    forces = forces_all[index]
    return BranchAndBoundResult(index, forces, data.exact_slack(index, forces),
                                float(costs[index]), costs, status, solver.nodes,
                                solver.retries, solver.failures, details)


def _solve_leaf(data, i, program, solver, costs, forces_all) -> float:
    """Solves leaf i (default settings, then the tight ones if needed); fills costs[i]
    (its cost, inf if OSQP proves it infeasible, nan if unsolved) and forces_all[i]."""
    for attempt in (0, 1):
        z, status = solver.solve(program.set_leaf(data, i), attempt)
        if z is not None:
            forces = leaf_forces(data, i, z)[None]
            if _forces_pass(data, np.array([i]), forces)[0]:
                forces_all[i] = forces[0]
                costs[i] = _costs(data, np.array([i]), forces)[0]
                return float(costs[i])
        elif status == _PRIMAL_INFEASIBLE or (attempt == 1 and status in _INFEASIBLE):
            costs[i] = np.inf
            return float("inf")
    solver.failures += 1
    return float("nan")


def _forces_pass(data, batch, forces) -> np.ndarray:
    """(n,) bool: the leaves' forces inside every pyramid and cap, zero before arrival."""
    violation = _cone_violation(data, batch, forces)  # (n, K)
    early = np.where(data.early[batch][..., None], np.abs(forces), 0.0).max(axis=(1, 2))
    return (violation.max(axis=1) <= CONE_TOLERANCE_N) & (early <= CONE_TOLERANCE_N)


@contextlib.contextmanager
def _quiet_c_stdout():
    """OSQP's polish prints "Polishing not needed ..." to C stdout whatever its verbose
    setting; route file descriptor 1 to /dev/null around the solves."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        os.dup2(_devnull(), fd)
        yield
    finally:
        _LIBC.fflush(None)
        os.dup2(saved, fd)
        os.close(saved)


@functools.lru_cache(maxsize=1)
def _devnull() -> int:
    """A write descriptor on /dev/null, opened once per process."""
    return os.open(os.devnull, os.O_WRONLY)


_LIBC = ctypes.CDLL(None)


def _cone_violation(data, batch, forces):
    surface = np.einsum("nij,nki->nkj", data.rotations[batch], forces)
    f_b, f_t, f_n = surface[..., 0], surface[..., 1], surface[..., 2]
    mu_f_n = data.mu[batch, None] * f_n
    rows = np.stack([np.abs(f_b) - mu_f_n, np.abs(f_t) - mu_f_n,
                     f_n - data.max_normal_force[batch, None], -f_n,
                     forces[..., 2] - data.f_z_cap], axis=-1)
    return rows.max(axis=-1)


def _costs(data, batch, forces):
    surface = np.einsum("nij,nki->nkj", data.rotations[batch], forces)
    return np.einsum("nkj,j->n", surface * surface, np.array([1.0, 1.0, data.kappa]))
