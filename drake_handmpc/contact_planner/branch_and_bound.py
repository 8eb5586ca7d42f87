"""A branch-and-bound of our own for the contact MIQP, every node an OSQP QP through Drake.

The tree: the one-hot binary is branched on which candidate, so the root has
N_c children and each child ``b_i = 1`` is a leaf, candidate i's own QP
(:func:`~drake_handmpc.contact_planner.program.build_leaf_program`: the hull
rows at b_i = 1, the early-step rows, the candidate's cost block). Every leaf
is one ``MathematicalProgram`` solved by Drake's ``OsqpSolver`` (polished); a
leaf OSQP proves infeasible costs inf; a leaf whose answer is not a success,
not finite, or leaves a pyramid row violated by more than
:data:`CONE_TOLERANCE_N` is solved again with :data:`TIGHT_SETTINGS`; one that
still fails keeps cost nan and is counted (``failures``, status
``bnb_unsolved``), never replaced by another method. The incumbent is the
cheapest solved leaf; its forces, cost and slack are its own solve's.

No node is pruned, by measurement: a valid bound has to cost less than the
leaves it saves, and none here does. Measured on bench-miqp instances (QP1,
8 instances with a feasible candidate per cell, wall time on the 2-core
machine at load average 5-10, so about 3x its CPU time):

===============================  ============  ============  =============
                                 K=4, N_c=5    K=8, N_c=10   K=16, N_c=40
===============================  ============  ============  =============
every leaf, one solve each (*)   9.0 ms        17.4 ms       95.8 ms
hull relaxation (root) only      6.2 ms        75.2 ms       1020 ms
  its OSQP iterations            75            2175          4000 (limit)
  solved / 8                     8             6             2
  its bound / the optimum        0.34          0.17          0.12
feasible leaves in one QP        1.5 ms        6.7 ms        43.1 ms
Drake's B&B on the program       13.2 ms       149 ms        not run
  cost off by > 1e-4 rel         6 / 8         2 / 8
===============================  ============  ============  =============

(*) the first version of this search; the leaf program built once per call
and one vectorized check of all answers later took it to 2.4, 4.7 and 17.4
ms of CPU time in those cells (``drake-handmpc bench-miqp``).

- The hull relaxation with its quadratic (not perspective) cost has the value
  ``min sum b_i^2 c_i = 1 / sum(1 / c_i)``, 0.12-0.34 of the optimum: it prunes
  no leaf, and OSQP needs far more iterations on it (its optimum is a
  degenerate vertex where every infeasible candidate's block collapses to
  b_i = 0) than on all the leaves together (25-125 iterations each).
- One block-diagonal QP with every leaf is infeasible as a whole when one
  leaf is. Holding only the feasible ones it is the fastest line above, but
  finding them costs more than it saves: one QP with every block's rows
  relaxed by a margin (cost ``sum t^2``) took 1125 OSQP iterations (240 ms)
  at K=16, N_c=40; the hull form without the one-hot row and with the cost
  ``sum (1 - b_i)^2`` (b_i = 1 exactly where leaf i is feasible) still had
  b = 0.22 for an infeasible candidate after 4000 iterations (one of its
  f_z intervals closes to within 1e-3 N).
- Drake's ``MixedIntegerBranchAndBound`` runs its root relaxation in its
  constructor and does not pass solver options to its node solves (OSQP's
  default tolerance 1e-3); on the program from the builder it answered
  off by more than 1e-4 relative on 8 of 16 instances and took 13-149 ms.
- QP2 leaves are posed over the forces (the exact image of the slack box and
  its McCormick rows, see :mod:`~drake_handmpc.contact_planner.program`):
  75-100 OSQP iterations there, against 900 to more than 40000 (the
  iteration limit) on the slack-and-McCormick form of the same leaf, whose
  Hessian is singular in S_z and W.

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

from drake_handmpc.contact_planner.program import (
    LeafProgram,
    MiqpData,
    leaf_forces,
)

CONE_TOLERANCE_N = 1e-7
"""Largest pyramid-row violation in N accepted in a returned force (tighter solve otherwise)."""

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
            explored leaf, inf where the leaf is infeasible or the candidate
            unreachable, nan where not explored (node limit) or unsolved.
        status: "bnb_optimal", or what went wrong ("bnb_node_limit", "bnb_unsolved: ...").
        nodes: OSQP solves. retries: solves repeated with the tighter settings.
        failures: nodes still unsolved after the tighter settings.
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


def solve_branch_and_bound(data: MiqpData, max_nodes: int) -> BranchAndBoundResult:
    """The MIQP of ``data`` by branch-and-bound over the one-hot binary (see the module doc)."""
    N, K = data.N, data.K
    costs = np.full(N, np.nan)
    costs[~data.allowed] = np.inf
    solver = _Solver(max_nodes)
    forces_all = np.zeros((N, K, 3))
    with _quiet_c_stdout():
        status = _explore(data, solver, costs, forces_all)
    if solver.failures and status == "bnb_optimal":
        status = f"bnb_unsolved: {solver.failures} leaf QP(s) OSQP did not solve"
    details = {"nodes": solver.nodes, "retries": solver.retries, "failures": solver.failures}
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


def _explore(data, solver, costs, forces_all) -> str:
    """Solves the leaf of every allowed candidate; fills costs and forces in place.

    First pass: every leaf with the default settings. Then one vectorized check
    of all answers (pyramid rows and the foot-load cap within
    :data:`CONE_TOLERANCE_N`, zero force before the hand arrives); a leaf that
    fails it, was not solved, or was called infeasible only inaccurately is
    solved again with the tight settings. OSQP's primal infeasibility verdict
    gives cost inf; a leaf still unsolved keeps nan and counts as a failure.
    """
    allowed = np.flatnonzero(data.allowed)
    if allowed.size == 0:
        return "bnb_optimal"
    program = LeafProgram(data, allowed)
    answers = {}
    retry = []
    try:
        for i in allowed:
            z, status = solver.solve(program.set_leaf(int(i)), 0)
            if z is not None:
                answers[int(i)] = z
            elif status == _PRIMAL_INFEASIBLE:
                costs[i] = np.inf
            else:
                retry.append(int(i))
        if answers:
            solved = np.array(sorted(answers))
            forces = np.stack([leaf_forces(data, i, answers[i]) for i in solved])
            ok = _forces_pass(data, solved, forces)
            forces_all[solved[ok]] = forces[ok]
            costs[solved[ok]] = _costs(data, solved[ok], forces[ok])
            retry.extend(int(i) for i in solved[~ok])
        for i in sorted(retry):
            z, status = solver.solve(program.set_leaf(i), 1)
            if z is not None:
                forces = leaf_forces(data, i, z)[None]
                if _forces_pass(data, np.array([i]), forces)[0]:
                    forces_all[i] = forces[0]
                    costs[i] = _costs(data, np.array([i]), forces)[0]
                    continue
            if status in _INFEASIBLE:
                costs[i] = np.inf
                continue
            solver.failures += 1
    except _NodeLimit:
        return "bnb_node_limit"
    return "bnb_optimal"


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
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, fd)
        yield
    finally:
        _LIBC.fflush(None)
        os.dup2(saved, fd)
        os.close(saved)
        os.close(null)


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
