"""The contact-location MIQP of the paper's Sec. IV-D and its solver back ends.

One binary ``b_i`` per candidate with ``sum_i b_i = 1``; the chosen candidate
must apply, at every step k of the Delta Z trajectory, a force inside its
friction pyramid that produces the shift (QP1) or a shift within the slack box
(QP2), and no force before the hand arrives; the cost sums
``f_b^2 + f_t^2 + kappa f_n^2`` over the steps.

The program: :mod:`~drake_handmpc.contact_planner.program` turns the data into
the hull-form MIQP (stacked arrays, and a Drake ``MathematicalProgram`` with
binaries from them); the ``branch_and_bound`` and ``gurobi`` back ends solve
that same data.

Back ends of :func:`plan_contact`:

- ``enumerate`` (:mod:`~drake_handmpc.contact_planner.enumerate`): the best of
  N_c separable problems, each step in closed form (QP1) or by exact
  force-space enumeration (QP2). Exact; the reference for the others.
- ``branch_and_bound`` (:mod:`~drake_handmpc.contact_planner.branch_and_bound`):
  a best-first branch-and-bound over the one-hot binary that prunes by a
  per-leaf lower bound and solves the leaves it keeps as QPs through Drake's
  ``OsqpSolver``. Its answer (index, forces, ``s_z``, cost and
  ``candidate_costs``) comes from its own solves only; a node OSQP does not
  solve is re-solved with tighter settings, and what still fails is counted
  in ``status`` and ``details``, never replaced by another back end.
- ``gurobi`` (:mod:`~drake_handmpc.contact_planner.gurobi`): the same MIQP
  data in gurobipy (an optional package: without it, asking for this back end
  raises ConfigError naming gurobipy); its answer is Gurobi's own. The
  size-limited PyPI license refuses models over 200 variables with a
  quadratic term: ``status = "skipped: license size"`` and no choice.

``solve_time_s`` is the wall time of the whole :func:`plan_contact` call
(validation, program data and the back end's solves). ``candidate_costs``
holds what the back end itself computed, see :class:`ContactPlan`.

For a 10 Hz planner: pass :class:`~drake_handmpc.core.contacts.CandidateArrays`
(stack once with :func:`~drake_handmpc.core.contacts.stack_candidates`) to skip
restacking, and the reachability mask and N_D steps from
:mod:`drake_handmpc.core.contacts`.

May import: core, contact_force.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.contact_force import FORMULATIONS, validate_trajectory
from drake_handmpc.contact_planner.branch_and_bound import solve_branch_and_bound
from drake_handmpc.contact_planner.enumerate import exact_tables, infeasibility_reasons
from drake_handmpc.contact_planner.gurobi import (
    GUROBI_SIZE_LIMIT,
    gurobi_available,
    require_gurobipy,
    solve_gurobi,
)
from drake_handmpc.contact_planner.program import (
    build_program,
    miqp_data,
    variable_count,
)
from drake_handmpc.core.contacts import CandidateArrays, stack_candidates
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_nonnegative,
    require_positive,
    require_positive_int,
)

METHODS = ("enumerate", "branch_and_bound", "gurobi")
GUROBI_INFEASIBLE_STATUSES = ("gurobi_status_3", "gurobi_status_4")
"""Gurobi's INFEASIBLE and INF_OR_UNBD: the statuses where each candidate's reason is told."""
TRIGGERS = ("slack", "dcm")
"""Values of ``ContactPlannerConfig.trigger``."""
REPLANNING = ("switch", "commit")
"""Values of ``ContactPlannerConfig.replanning``."""
CONTACT_COM_SOURCES = ("measured", "plan")
"""Values of ``ContactPlannerConfig.contact_com``."""
CONTACT_POINT_SOURCES = ("candidate", "palm")
"""Values of ``ContactPlannerConfig.contact_point``."""


@dataclass
class ContactPlannerConfig:
    """Settings of the Stage-2 hand-contact planner (Algorithm 1 of the paper)."""

    kappa: float = 1.0  # weight of f_n^2 in the cost, dimensionless (> 0)
    formulation: str = "qp1"  # "qp1" (exact shift) or "qp2" (slack box)
    method: str = "branch_and_bound"
    """Back end of plan_contact, one of METHODS. ``branch_and_bound`` (the design's
    contact planner; its own OSQP solves) is the default on both plants; ``enumerate``
    (exact, closed form per step) is the reference and gives the same runs (the demo
    and lipm-push: same summaries and trajectories, timing aside)."""
    zmp_slack_bound: float = 0.02  # QP2's |S_z| bound, in m
    arm_length: float = 0.75  # reach from the shoulder point, in m
    hand_speed: float = 1.7
    reach_delay: float = 0.1
    """The reach-time model, ``distance / hand_speed + reach_delay`` (m/s and s): the
    time to the touch for a hand ``distance`` m from the candidate, recomputed at every
    tick from the hand's current point (the overhead is the slow final approach, still
    ahead until the touch). The defaults take the overhead as 0.1 s and the speed from
    the humanoid demo's reach (0.455 m in 0.37 s, predicted 0.368 s). On
    seven pushed humanoid runs (0.28 to 0.84 m, 0.31 to 0.40 s) the model is off by
    -0.04 to +0.20 s: the humanoid's reach hardly depends on the distance (the palm
    task crosses most of it in about 0.2 s, the approach guard takes the last 3 cm
    slowly), so far candidates are predicted late. The least-squares line through those
    runs (0.29 s + distance / 7.5 m/s, within 0.02 s of each) made the demo's contact
    chatter (29 touches in 2 contacts at 150 N: the plan then asks less of the hand and
    the contact lingers at a few newtons). The reduced model's kinematic hand follows
    this model."""
    trigger: str = "slack"
    """What calls the hand, one of TRIGGERS (the same threshold rule for both).

    ``slack``: Delta Z is the Stage-1 slack S of the walking plan (the MPC plans
    with N_D = the fastest reach). ``dcm``: while the hand is free the MPC plans
    pure stepping (N_D = N) and Delta Z is the smallest constant shift from the
    fastest reach on that makes that state capturable,
    :func:`drake_handmpc.walking.minimal_capture_shift` (``-e / G``: e the plan's
    horizon-end capture-point error outside its virtual footstep's box, G =
    1 + d xi_N / d S of the MPC's discrete model). Stage 2 is unchanged."""
    slack_trigger_threshold: float = 0.05
    """The hand is called when max |Delta Z| over the horizon exceeds this, in m.

    One rule and one default for every plant: Delta Z below 5 cm is a shift the
    feet can give themselves (the foot's ZMP range reaches 5.4 cm beyond the
    0.1-scaled conservative box laterally); the capture-mode plan asks for
    tens of cm on the first tick after a push stepping cannot absorb, so the
    threshold does not delay the reach. After a recovery the wall-side foot
    stands at the no-step limit, a stance the conservative box calls marginal:
    the plan then asks for 1-10 cm, and a 1 cm trigger called the hand straight
    back. The paper's Stage 1 (``mpc.terminal: none``) keeps S near 1e-4 m until
    too late, so it needs a far smaller value to react at all."""
    release_threshold: float = 0.003
    """The hand lets go (or abandons a reach) once max |S| of the plan is below this, m.

    3 mm is ~1.7 N of hand force; 1e-4 m is within reach of the penalty residue
    of a plan whose N_D is 0 (the hand in contact makes slack available from the
    first sample): the hand then stayed on the wall for seconds holding ~1 N."""
    replanning: str = "commit"
    """While reaching, one of REPLANNING: ``switch`` re-solves the MIQP on every new
    walking plan until contact (Algorithm 1) and moves to another candidate only if
    it is cheaper than the current one by ``switch_margin`` and the hand is farther
    than ``switch_lock_distance_m`` from the current target; ``commit`` (the default)
    solves once at the trigger and holds the choice. Measured on the humanoid demo
    (6 s, one run each): ``switch`` moved the reach from one candidate to another
    and the hand touched 43 times in 2 planned contacts (peak 334 N for a 176 N
    plan, 15.6 % of the contact samples slipping); ``commit`` touched 5 times in 3
    (peak 191 N for 206 N, 0.6 % slipping; both before the 0.25 s release hold, with
    which ``commit`` touches once in one contact). On the reduced model both give the
    same contact."""
    switch_margin: float = 0.2
    """Relative cost drop that justifies a switch, in [0, 1): new < (1 - margin) old."""
    switch_lock_distance_m: float = 0.1
    """No switch once the hand is within this distance of its current target, m."""
    max_branch_and_bound_nodes: int = 1000  # OSQP solves the branch_and_bound back end may use
    contact_friction_margin: float = 1.0
    """In contact, the force QP uses this fraction of the candidate's friction
    coefficient (in (0, 1]; 1: none), keeping the plan off the cone's edge; a plan with
    no force inside that cone is solved again in the candidate's full cone (counted in
    the summary's ``force_qp_full_cone``)."""
    contact_com: str = "plan"
    """The in-contact force QP's CoM and CoM acceleration, one of CONTACT_COM_SOURCES:
    ``plan`` (both from the stored walking plan at the current time, one consistent
    pair) or ``measured`` (the measured CoM with the plan's acceleration)."""
    contact_point: str = "candidate"
    """The in-contact force QP's contact point, one of CONTACT_POINT_SOURCES: the
    candidate's nominal point, or ``palm`` (the measured palm's foot on the candidate's
    surface plane)."""

    out_of_reach_after_s: float = 2.2
    """The planner reports the hand out of reach (its ``hand_out_of_reach`` output, which
    ``mpc.out_of_reach_polygon_scale`` acts on) once the hand is free and no candidate has
    been within the arm's reach for this long, s (no candidate since the start counts as
    long ago). The default is one stride of the default gait, so that a wall at the edge
    of reach, which the shoulder's sway brings within reach once per stride, does not
    switch Stage 1's polygon back and forth while walking."""

    def validate(self) -> ContactPlannerConfig:
        """Raises ConfigError naming the field and value; returns self."""
        require_positive("contact_planner.kappa", self.kappa)
        if self.formulation not in FORMULATIONS:
            raise ConfigError(
                f"contact_planner.formulation={self.formulation!r} must be one of {FORMULATIONS}"
            )
        if self.method not in METHODS:
            raise ConfigError(f"contact_planner.method={self.method!r} must be one of {METHODS}")
        if self.method == "gurobi":
            require_gurobipy("contact_planner.method")
        require_nonnegative("contact_planner.zmp_slack_bound", self.zmp_slack_bound)
        require_positive("contact_planner.arm_length", self.arm_length)
        require_positive("contact_planner.hand_speed", self.hand_speed)
        require_nonnegative("contact_planner.reach_delay", self.reach_delay)
        if self.trigger not in TRIGGERS:
            raise ConfigError(f"contact_planner.trigger={self.trigger!r} must be one of {TRIGGERS}")
        if self.replanning not in REPLANNING:
            raise ConfigError(f"contact_planner.replanning={self.replanning!r} must be one of "
                              f"{REPLANNING}")
        margin = require_nonnegative("contact_planner.switch_margin", self.switch_margin)
        if margin >= 1.0:
            raise ConfigError(f"contact_planner.switch_margin={self.switch_margin!r} must be "
                              "in [0, 1)")
        require_nonnegative("contact_planner.switch_lock_distance_m",
                            self.switch_lock_distance_m)
        margin = require_positive("contact_planner.contact_friction_margin",
                                  self.contact_friction_margin)
        if margin > 1.0:
            raise ConfigError(f"contact_planner.contact_friction_margin="
                              f"{self.contact_friction_margin!r} must be in (0, 1]")
        if self.contact_com not in CONTACT_COM_SOURCES:
            raise ConfigError(f"contact_planner.contact_com={self.contact_com!r} must be one "
                              f"of {CONTACT_COM_SOURCES}")
        if self.contact_point not in CONTACT_POINT_SOURCES:
            raise ConfigError(f"contact_planner.contact_point={self.contact_point!r} must be "
                              f"one of {CONTACT_POINT_SOURCES}")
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
        require_nonnegative("contact_planner.out_of_reach_after_s", self.out_of_reach_after_s)
        return self


@dataclass(frozen=True)
class ContactPlan:
    """The planner's answer.

    Fields:
        index: chosen candidate (None when no candidate is feasible; see reason).
        name: its name ("" when None).
        forces: (K, 3) world-frame force on the robot in N (zeros when None).
        s_z: (K, 2) QP2 slack in m: the slack S* that eq. 8 needs for the
            returned forces (zeros for QP1).
        cost: N^2, inf when index is None.
        candidate_costs: (N_c,) N^2, what the back end computed itself:
            ``enumerate``: every candidate's exact cost (inf where infeasible
            or unreachable); ``branch_and_bound``: the cost of every leaf it
            solved, inf where its bound or OSQP proved the leaf infeasible or
            the candidate is unreachable, nan where it pruned the leaf (bound at
            or above the incumbent) or did not solve it (node limit, or a leaf
            OSQP failed on, counted in ``details``; the bounds are
            ``details["bounds"]``); ``gurobi``: the
            chosen candidate's cost, inf where unreachable, nan elsewhere.
        method: the back end asked for.
        status: what happened ("exact", "bnb_optimal", "bnb_node_limit",
            "bnb_unsolved: ...", "gurobi_optimal", "skipped: license size", ...).
        reason: why index is None ("" otherwise).
        solve_time_s: wall time of the whole plan_contact call, s.
        backend_cost: the objective the back end reported, N^2 (inf if none).
        details: back-end specifics (branch_and_bound: nodes, retries, failures;
            gurobi: its own runtime and status); with no feasible candidate,
            ``candidate_reasons``: each infeasible candidate's name -> why (out of
            reach, reach time, force limit, foot load, friction cone, with the steps).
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


def _reason_none(N, reachable, candidate_reasons=None) -> str:
    if N == 0:
        return "no candidates"
    head = ("no candidate is reachable" if reachable is not None and not np.any(reachable)
            else "no candidate is feasible at every step")
    if not candidate_reasons:
        return head
    return f"{head}: " + "; ".join(
        f"{name!r}: {why}" for name, why in candidate_reasons.items())


def _candidate_reasons(arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable,
                       reach_steps, exact=None) -> dict[str, str]:
    """Each infeasible candidate's reason (``enumerate.infeasibility_reasons``), from the
    exact tables. For ``branch_and_bound`` and ``gurobi`` it runs only after the back end has
    answered "no feasible candidate": a diagnosis of that answer, never its source."""
    if exact is None:
        exact = exact_tables(arrays, delta, com, cdd, mass, kappa, formulation, slack,
                             reachable, reach_steps)
    return infeasibility_reasons(arrays, delta, com, cdd, mass, kappa, formulation, slack,
                                 reachable, reach_steps, exact)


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
    exhaustive: bool = False,
    solve_leaves=(),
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
            step N_D[i] on (its force is zero before).
        max_branch_and_bound_nodes: OSQP solves ``branch_and_bound`` may use (>= 1).
        exhaustive: ``branch_and_bound`` solves every leaf (no pruning).
        solve_leaves: candidate indices ``branch_and_bound`` solves whatever their
            bound (so that their cost is in ``candidate_costs``).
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
    if method == "gurobi":
        require_gurobipy()
    slack = require_nonnegative("zmp_slack_bound", zmp_slack_bound)
    max_nodes = require_positive_int("max_branch_and_bound_nodes", max_branch_and_bound_nodes)
    N, K = len(arrays), delta.shape[0]
    reachable, reach_steps = _validate_masks(N, reachable, reach_steps)
    if N == 0:
        return _plan(arrays, K, None, None, None, float("inf"), np.zeros(0), method,
                     "exact" if method == "enumerate" else f"{method}: no candidates",
                     "no candidates", start)
    if method == "enumerate":
        exact = exact_tables(arrays, delta, com, cdd, mass, kappa, formulation, slack,
                             reachable, reach_steps)
        index = int(np.argmin(exact.costs))
        if not np.isfinite(exact.costs[index]):
            reasons = _candidate_reasons(arrays, delta, com, cdd, mass, kappa, formulation,
                                         slack, reachable, reach_steps, exact)
            return _plan(arrays, K, None, None, None, float("inf"), exact.costs, method,
                         "exact", _reason_none(N, reachable, reasons), start,
                         details={"candidate_reasons": reasons})
        return _plan(arrays, K, index, exact.forces_of(index), exact.s_z_of(index),
                     float(exact.costs[index]), exact.costs, method, "exact", "", start,
                     backend_cost=float(exact.costs[index]))
    data = miqp_data(arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable,
                     reach_steps, hull=method == "gurobi")
    if method == "branch_and_bound":
        result = solve_branch_and_bound(data, max_nodes, exhaustive=exhaustive,
                                        solve_leaves=solve_leaves)
        details = dict(result.details)
        if result.index is None:
            details["candidate_reasons"] = _candidate_reasons(
                arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable, reach_steps)
            reason = _reason_none(N, reachable, details["candidate_reasons"])
            if result.failures or result.status != "bnb_optimal":
                reason = f"{reason}; {result.status}"
            return _plan(arrays, K, None, None, None, float("inf"), result.candidate_costs,
                         method, result.status, reason, start, details=details)
        return _plan(arrays, K, result.index, result.forces, result.s_z, result.cost,
                     result.candidate_costs, method, result.status, "", start,
                     backend_cost=result.cost, details=details)
    answer = solve_gurobi(data)
    costs = np.where(data.allowed, np.nan, np.inf)
    if answer["index"] is None:
        details = dict(answer["details"])
        reason = answer["reason"]
        if answer["status"] in GUROBI_INFEASIBLE_STATUSES:
            details["candidate_reasons"] = _candidate_reasons(
                arrays, delta, com, cdd, mass, kappa, formulation, slack, reachable, reach_steps)
            reason = _reason_none(N, reachable, details["candidate_reasons"])
        return _plan(arrays, K, None, None, None, float("inf"), costs, method,
                     answer["status"], reason, start, details=details)
    index = answer["index"]
    forces = answer["forces"]
    cost = float(answer["cost"])
    costs[index] = cost
    return _plan(arrays, K, index, forces, data.exact_slack(index, forces), cost, costs,
                 method, answer["status"], "", start, backend_cost=cost,
                 details=answer["details"])


def _plan(arrays, K, index, forces, s_z, cost, costs, method, status, reason, start,
          backend_cost=float("inf"), details=None) -> ContactPlan:
    if index is None:
        return ContactPlan(
            index=None, name="", forces=np.zeros((K, 3)), s_z=np.zeros((K, 2)),
            cost=float("inf"), candidate_costs=costs, method=method, status=status,
            reason=reason, solve_time_s=time.perf_counter() - start,
            backend_cost=backend_cost, details=details or {},
        )
    return ContactPlan(
        index=int(index), name=arrays.names[index], forces=forces, s_z=s_z, cost=float(cost),
        candidate_costs=costs, method=method, status=status, reason=reason,
        solve_time_s=time.perf_counter() - start, backend_cost=backend_cost,
        details=details or {},
    )


def miqp_variable_count(N: int, K: int, formulation: str) -> int:
    """Variables of the hull-form MIQP: N binaries plus nv continuous per candidate and step."""
    return variable_count(N, K, formulation)


__all__ = [
    "GUROBI_SIZE_LIMIT",
    "METHODS",
    "CandidateArrays",
    "ContactPlan",
    "ContactPlannerConfig",
    "build_program",
    "gurobi_available",
    "miqp_data",
    "miqp_variable_count",
    "plan_contact",
]
