"""The branch_and_bound back end on its own: exact against enumerate, own answers, no fallback."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_handmpc import ConfigError
from drake_handmpc.contact_force import FOOT_LOAD_MARGIN
from drake_handmpc.contact_planner import build_program, miqp_data, plan_contact
from drake_handmpc.core import lipm
from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal, stack_candidates
from drake_handmpc.experiments.bench_miqp import random_instance

MASS = 62.5  # kg


def _random_problem(rng, N, K):
    """Candidates with rotated and spun frames, mixed cones and limits, masks and N_D."""
    candidates = []
    for i in range(N):
        normal = np.array([-1.0, 0.0, 0.0]) + 0.8 * rng.normal(size=3)
        spin = RotationMatrix.MakeZRotation(rng.uniform(0.0, 2.0 * np.pi)).matrix()
        R = rotation_from_normal(normal) @ spin
        f_max = rng.uniform(20.0, 80.0) if rng.random() < 0.4 else rng.uniform(80.0, 400.0)
        candidates.append(ContactCandidate(
            (rng.uniform(0.3, 0.7), rng.uniform(-0.6, 0.6), rng.uniform(0.5, 1.5)), R,
            rng.uniform(0.1, 1.2), f_max, name=f"c{i}"))
    ramp = np.linspace(rng.uniform(0.0, 0.6), 1.0, K)
    delta = np.column_stack([-rng.uniform(0.0, 0.06) * ramp, rng.uniform(-0.03, 0.03) * ramp])
    delta[rng.random(K) < 0.15] = 0.0  # some quiet steps
    c_z = rng.uniform(0.7, 0.9)
    com = np.column_stack([np.linspace(0.0, rng.uniform(0.0, 0.15), K),
                           rng.uniform(-0.05, 0.05, K), np.full(K, c_z)])
    cdd = np.column_stack([rng.uniform(-1.5, 2.0, K), rng.uniform(-0.8, 0.8, K)])
    options = {
        "formulation": "qp2" if rng.random() < 0.5 else "qp1",
        "kappa": float(rng.uniform(0.3, 2.0)),
        "zmp_slack_bound": float(rng.uniform(0.003, 0.03)),
        "reachable": (rng.random(N) > 0.2) if rng.random() < 0.5 else None,
        "reach_steps": (rng.integers(0, K // 2 + 2, N) if rng.random() < 0.6 else None),
    }
    return candidates, delta, com, cdd, options


def _check_forces(plan, candidates, delta, com, cdd, options):
    """The returned forces against independent computations on the chosen candidate."""
    chosen = candidates[plan.index]
    # Inside the pyramid and under the foot-load cap, 1e-6 N.
    assert np.max(chosen.cone_violation(plan.forces)) <= 1e-6
    assert np.max(plan.forces[:, 2]) <= (1.0 - FOOT_LOAD_MARGIN) * MASS * lipm.GRAVITY + 1e-6
    # No force before the hand arrives.
    if options["reach_steps"] is not None:
        early = np.arange(len(delta)) < options["reach_steps"][plan.index]
        assert np.all(np.abs(plan.forces[early]) <= 1e-6)
    # The cost is the force's own cost (surface frame, by hand).
    surface = chosen.to_surface(plan.forces)
    by_hand = float(np.sum(surface[:, 0] ** 2 + surface[:, 1] ** 2
                           + options["kappa"] * surface[:, 2] ** 2))
    assert plan.cost == pytest.approx(by_hand, rel=1e-9, abs=1e-9)
    # Eq. 7 on the forces gives the shift (QP1) or a shift within the slack box (QP2).
    p = np.tile(chosen.position, (len(delta), 1))
    shift = lipm.delta_zmp(MASS, com, cdd, p, plan.forces)
    if options["formulation"] == "qp1":
        np.testing.assert_allclose(shift, delta, atol=1e-7)
    else:
        assert np.all(np.abs(shift - delta) <= options.get("zmp_slack_bound", 0.02) + 1e-7)
        np.testing.assert_allclose(plan.s_z, shift - delta, atol=1e-9)


def _solve_both(candidates, delta, com, cdd, options):
    reference = plan_contact(candidates, delta, com, cdd, mass=MASS, **options)
    plan = plan_contact(candidates, delta, com, cdd, mass=MASS, method="branch_and_bound",
                        **options)
    return reference, plan


def _assert_exact(reference, plan, candidates, delta, com, cdd, options):
    assert plan.status == "bnb_optimal", plan.status
    assert plan.details["failures"] == 0
    if reference.index is None:
        assert plan.index is None, (plan.index, plan.cost)
        return
    assert plan.index is not None, plan.reason
    # Same optimal cost; a different index only where the costs tie.
    assert plan.cost == pytest.approx(reference.cost, rel=1e-4, abs=1e-9)
    _check_forces(plan, candidates, delta, com, cdd, options)


def test_best_first_equals_exhaustive_and_enumerate_on_1000_random_instances():
    """Best-first with pruning answers what the exhaustive search answers (1e-6 relative on
    the cost, the same index up to ties), and both what enumerate answers; every bound is
    at most its leaf's optimum on every leaf the exhaustive search solved; pruned leaves
    are counted and are exactly the nan entries."""
    rng = np.random.default_rng(20180521)
    # Mostly small instances (the sweep stays fast), a few at Table I's largest sizes.
    sizes = [(int(rng.integers(1, 7)), int(rng.integers(1, 5))) for _ in range(988)]
    sizes += [(20, 8)] * 4 + [(40, 8)] * 2 + [(10, 16)] * 2 + [(20, 16)] * 1 + [(40, 16)] * 3
    chosen = {"qp1": 0, "qp2": 0}
    pruned = proved = bounds_checked = leaves_solved = leaves = compared = 0
    for number, (N, K) in enumerate(sizes):
        candidates, delta, com, cdd, options = _random_problem(rng, N, K)
        plan = plan_contact(candidates, delta, com, cdd, mass=MASS, method="branch_and_bound",
                            **options)
        full = plan_contact(candidates, delta, com, cdd, mass=MASS, method="branch_and_bound",
                            exhaustive=True, **options)
        # Enumerate on every QP1 instance and every fifth small QP2 one (its exact QP2 is
        # ~20x slower than the rest of this loop); the forces are checked by hand on all.
        if options["formulation"] == "qp1" or (number % 5 == 0 and N * K <= 24):
            reference = plan_contact(candidates, delta, com, cdd, mass=MASS, **options)
            _assert_exact(reference, plan, candidates, delta, com, cdd, options)
            _assert_exact(reference, full, candidates, delta, com, cdd, options)
            finite = np.isfinite(reference.candidate_costs)
            np.testing.assert_array_equal(np.isfinite(full.candidate_costs), finite)
            np.testing.assert_allclose(full.candidate_costs[finite],
                                       reference.candidate_costs[finite], rtol=1e-6, atol=1e-9)
            compared += 1
        for answer in (plan, full):
            assert answer.status == "bnb_optimal" and answer.details["failures"] == 0
            assert (answer.index is None) == (full.index is None)
            if answer.index is not None:
                _check_forces(answer, candidates, delta, com, cdd, options)
        chosen[options["formulation"]] += plan.index is not None
        if full.index is not None:
            assert plan.cost == pytest.approx(full.cost, rel=1e-6, abs=1e-9)
            # Same index, or one whose exhaustive cost ties with the exhaustive optimum.
            assert full.candidate_costs[plan.index] == pytest.approx(full.cost, rel=1e-6,
                                                                     abs=1e-9)
        # Exhaustive: every allowed leaf solved (no nan), none pruned.
        assert full.details["pruned"] == 0 and not np.any(np.isnan(full.candidate_costs))
        # Every bound at most its leaf's optimum on every solved leaf (a 1e-9 relative
        # margin for the solves' accuracy); an infinite bound only where OSQP finds the
        # leaf infeasible.
        bounds = full.details["bounds"]
        finite = np.isfinite(full.candidate_costs)
        assert np.all(bounds[finite] <= full.candidate_costs[finite] * (1 + 1e-9) + 1e-9)
        bounds_checked += int(np.sum(finite))
        # Best-first: solved leaves carry the exhaustive cost, proven-infeasible ones inf,
        # pruned ones nan (their bound at the optimum or above), and the counts say so.
        solved = np.isfinite(plan.candidate_costs)
        np.testing.assert_allclose(plan.candidate_costs[solved], full.candidate_costs[solved],
                                   rtol=1e-6, atol=1e-9)
        assert np.all(np.isinf(full.candidate_costs[np.isinf(plan.candidate_costs)]))
        assert plan.details["pruned"] == int(np.sum(np.isnan(plan.candidate_costs)))
        assert np.all(bounds[np.isnan(plan.candidate_costs)] >= plan.cost * (1 - 1e-9))
        pruned += plan.details["pruned"]
        proved += plan.details["proved_infeasible"]
        leaves_solved += plan.details["solved"]
        leaves += N
    assert len(sizes) == 1000
    # Not a vacuous sweep: both formulations choose a contact in many instances, leaves
    # are pruned and proved infeasible by their bounds.
    assert chosen["qp1"] >= 150 and chosen["qp2"] >= 150, chosen
    assert pruned >= 500 and proved >= 500 and bounds_checked >= 1000, (pruned, proved)
    assert compared >= 500
    print(f"chosen {chosen}; compared with enumerate {compared}; leaves {leaves}, solved "
          f"best-first {leaves_solved}, pruned {pruned}, proved infeasible by the bound "
          f"{proved}; bounds checked {bounds_checked}")


def test_every_bound_kind_is_below_every_leafs_exact_cost():
    """The three bounds (the dual one for QP2) never exceed enumerate's exact leaf cost and
    are infinite only where enumerate finds the leaf infeasible."""
    from drake_handmpc.contact_planner.branch_and_bound import leaf_bounds

    rng = np.random.default_rng(99)
    compared = 0
    for _ in range(60):
        N, K = int(rng.integers(1, 9)), int(rng.integers(1, 7))
        candidates, delta, com, cdd, options = _random_problem(rng, N, K)
        reference = plan_contact(candidates, delta, com, cdd, mass=MASS, **options)
        data = miqp_data(stack_candidates(candidates), delta, com, cdd, MASS,
                         options["kappa"], options["formulation"], options["zmp_slack_bound"],
                         options["reachable"], options["reach_steps"], hull=False)
        exact = reference.candidate_costs
        finite = np.isfinite(exact)
        kinds = ["unconstrained", "single_row"] + (["dual"] if options["formulation"] == "qp2"
                                                   else [])
        for kind in kinds:
            bounds = leaf_bounds(data, kind)
            assert np.all(bounds[finite] <= exact[finite] * (1 + 1e-9) + 1e-9), kind
            compared += int(np.sum(finite))
        if options["formulation"] == "qp1":
            # QP1's single-row bound is the leaf's optimum on every feasible leaf.
            np.testing.assert_allclose(leaf_bounds(data, "single_row")[finite], exact[finite],
                                       rtol=1e-9, atol=1e-9)
    assert compared >= 120


def test_solve_leaves_are_always_costed():
    """A leaf named in solve_leaves is solved whatever its bound (a re-planner's current
    candidate), so its cost is known; the others may be pruned."""
    rng = np.random.default_rng(12)
    checked = 0
    for _ in range(40):
        listed, delta, com, cdd = random_instance(rng, 10, 6)
        reference = plan_contact(listed, delta, com, cdd, mass=MASS, kappa=1.0)
        feasible = np.flatnonzero(np.isfinite(reference.candidate_costs))
        if reference.index is None or feasible.size < 2:
            continue
        other = int(feasible[feasible != reference.index][0])
        plan = plan_contact(listed, delta, com, cdd, mass=MASS, kappa=1.0,
                            method="branch_and_bound", solve_leaves=(other,))
        assert plan.candidate_costs[other] == pytest.approx(reference.candidate_costs[other],
                                                            rel=1e-6)
        assert plan.cost == pytest.approx(reference.cost, rel=1e-6)
        checked += 1
    assert checked >= 10


def test_branch_and_bound_never_calls_the_enumeration(monkeypatch):
    """The back end's answer is its own: with every exact solver replaced by a raise it
    still answers, the same as enumerate did before the patch."""
    rng = np.random.default_rng(7)
    problems = []
    for formulation in ("qp1", "qp2"):
        for _ in range(6):
            listed, delta, com, cdd = random_instance(rng, 6, 4)
            options = {"formulation": formulation, "kappa": 1.0,
                       "reach_steps": rng.integers(0, 2, 6)}
            problems.append((listed, delta, com, cdd, options,
                             plan_contact(listed, delta, com, cdd, mass=MASS, **options)))

    def forbidden(*args, **kwargs):
        raise AssertionError("branch_and_bound called an exact solver")

    import drake_handmpc.contact_force as contact_force
    import drake_handmpc.contact_planner as contact_planner
    import drake_handmpc.contact_planner.enumerate as enumerate_module

    for module, name in [(contact_force, "qp1_world_kernel"), (contact_force, "qp1_closed_form"),
                         (contact_force, "solve_qp2_force_space"),
                         (contact_force, "project_origin_onto_polytope"),
                         (contact_force, "solve_contact_force"),
                         (enumerate_module, "qp1_world_kernel"),
                         (enumerate_module, "solve_qp2_force_space"),
                         (enumerate_module, "exact_tables"), (contact_planner, "exact_tables")]:
        monkeypatch.setattr(module, name, forbidden)
    with pytest.raises(AssertionError, match="exact solver"):
        listed, delta, com, cdd, options, _ = problems[0]
        plan_contact(listed, delta, com, cdd, mass=MASS, **options)  # the patch is live
    # An infeasible plan's per-candidate reasons are a diagnosis that plan_contact adds
    # from the exact tables after the back end has answered (documented in plan_contact);
    # it is left out here so that everything the search itself does stays patched.
    monkeypatch.setattr(contact_planner, "_candidate_reasons", lambda *args, **kwargs: {})
    answered = 0
    for listed, delta, com, cdd, options, reference in problems:
        plan = plan_contact(listed, delta, com, cdd, mass=MASS, method="branch_and_bound",
                            **options)
        _assert_exact(reference, plan, listed, delta, com, cdd, options)
        answered += plan.index is not None
    assert answered >= 6


def test_the_builder_program_has_each_candidates_exact_cost_at_its_leaf():
    """The MIQP from the builder (hull rows, McCormick rows, early-step rows, one-hot),
    with b fixed to a unit vector and solved by Clarabel, costs what enumerate says."""
    from pydrake.solvers import ClarabelSolver

    rng = np.random.default_rng(11)
    solver = ClarabelSolver()
    compared = 0
    for number in range(16):
        N, K = 3, 3
        listed, delta, com, cdd = random_instance(rng, N, K)
        formulation = ("qp1", "qp2")[number % 2]
        steps = rng.integers(0, 2, N)
        reference = plan_contact(listed, delta, com, cdd, mass=MASS, kappa=1.0,
                                 formulation=formulation, reach_steps=steps)
        data = miqp_data(stack_candidates(listed), delta, com, cdd, MASS, 1.0, formulation,
                         0.02, None, steps)
        for i in range(N):
            unit = np.zeros(N)
            unit[i] = 1.0
            built = build_program(data, binary=False, b_lower=unit, b_upper=unit)
            result = solver.Solve(built.prog)
            if np.isfinite(reference.candidate_costs[i]):
                assert result.is_success()
                assert result.get_optimal_cost() == pytest.approx(
                    reference.candidate_costs[i], rel=1e-5, abs=1e-7)
                compared += 1
            else:
                assert not result.is_success()
    assert compared >= 10


def test_the_builder_makes_binaries_and_the_one_hot_row():
    rng = np.random.default_rng(3)
    listed, delta, com, cdd = random_instance(rng, 4, 5)
    data = miqp_data(stack_candidates(listed), delta, com, cdd, MASS, 1.0, "qp2", 0.02,
                     np.array([True, False, True, True]), None)
    built = build_program(data)
    prog = built.prog
    assert prog.num_vars() == 4 + 4 * 5 * 5
    binaries = [v for v in prog.decision_variables() if v.get_type().name == "BINARY"]
    assert len(binaries) == 4
    assert len(prog.linear_equality_constraints()) == 1  # sum b = 1
    # A few stacked constraint calls and one cost block per candidate, not one per step.
    assert len(prog.linear_constraints()) == 1
    assert len(prog.quadratic_costs()) == 4
    bounds = prog.bounding_box_constraints()[0].evaluator()
    np.testing.assert_array_equal(bounds.upper_bound(), [1.0, 0.0, 1.0, 1.0])  # unreachable


# --- instances the previous back end (Drake's MixedIntegerBranchAndBound) failed on ----------
# Found by a seeded search over bench_miqp.random_instance(np.random.default_rng([seed, K, N])).


@pytest.mark.parametrize("seed, K, N", [(13, 8, 10), (25, 8, 10), (35, 8, 10), (2, 16, 20)])
def test_regression_instances_where_drakes_branch_and_bound_raised(seed, K, N):
    """Drake's branch-and-bound raised "The problem is neither optimal nor unbounded" here."""
    listed, delta, com, cdd = random_instance(np.random.default_rng([seed, K, N]), N, K)
    options = {"formulation": "qp1", "kappa": 1.0, "reach_steps": None}
    reference, plan = _solve_both(listed, delta, com, cdd, options)
    assert reference.index is not None
    _assert_exact(reference, plan, listed, delta, com, cdd, options)


@pytest.mark.parametrize("seed, K, N", [(22, 16, 20), (51, 8, 20)])
def test_regression_instances_where_drakes_branch_and_bound_was_wrong_but_optimal(seed, K, N):
    """Drake's branch-and-bound called its choice optimal here, 0.39 % and 0.25 % above the
    optimum."""
    listed, delta, com, cdd = random_instance(np.random.default_rng([seed, K, N]), N, K)
    options = {"formulation": "qp1", "kappa": 1.0, "reach_steps": None}
    reference, plan = _solve_both(listed, delta, com, cdd, options)
    assert reference.index is not None
    _assert_exact(reference, plan, listed, delta, com, cdd, options)


@pytest.mark.parametrize("seed", [1, 4, 5])
def test_regression_early_steps_are_constraints_of_the_program(seed):
    """Without the presolve that hid it, the old program left the force before the hand
    arrives free and uncosted, and its branch-and-bound picked an infeasible candidate."""
    rng = np.random.default_rng([seed, 99])
    listed, delta, com, cdd = random_instance(rng, 4, 4)
    steps = rng.integers(0, 3, 4)
    options = {"formulation": "qp1", "kappa": 1.0, "reach_steps": steps}
    reference, plan = _solve_both(listed, delta, com, cdd, options)
    _assert_exact(reference, plan, listed, delta, com, cdd, options)
    # Every candidate that needs force before it arrives is infeasible for both.
    np.testing.assert_array_equal(np.isinf(plan.candidate_costs),
                                  np.isinf(reference.candidate_costs))


def test_node_limit_is_reported_and_bad_limits_raise():
    rng = np.random.default_rng(5)
    listed, delta, com, cdd = random_instance(rng, 6, 4)
    plan = plan_contact(listed, delta, com, cdd, mass=MASS, kappa=1.0,
                        method="branch_and_bound", max_branch_and_bound_nodes=2,
                        exhaustive=True)
    assert plan.status == "bnb_node_limit"
    assert plan.details["nodes"] == 2
    assert np.sum(~np.isnan(plan.candidate_costs)) <= 2  # the rest was never solved
    for bad in (0, -3):
        with pytest.raises(ConfigError, match="max_branch_and_bound_nodes"):
            plan_contact(listed, delta, com, cdd, mass=MASS, kappa=1.0,
                         method="branch_and_bound", max_branch_and_bound_nodes=bad)


def test_a_tilted_single_candidate_with_a_narrow_interval_is_solved_exactly():
    """A frame tilted so that eq. 8's line grazes the pyramid: a narrow feasible band."""
    R = RollPitchYaw(0.25, -0.3, 0.4).ToRotationMatrix().matrix() @ rotation_from_normal(
        (-1.0, 0.0, 0.0))
    candidates = [ContactCandidate((0.5, 0.1, 1.1), R, 0.35, 150.0)]
    K = 6
    delta = np.column_stack([-np.linspace(0.01, 0.03, K), np.linspace(0.0, 0.01, K)])
    com = np.tile([0.0, 0.0, 0.8], (K, 1))
    cdd = np.zeros((K, 2))
    for formulation in ("qp1", "qp2"):
        options = {"formulation": formulation, "kappa": 1.0, "reach_steps": None}
        reference, plan = _solve_both(candidates, delta, com, cdd, options)
        _assert_exact(reference, plan, candidates, delta, com, cdd, options)
