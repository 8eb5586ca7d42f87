"""The branch_and_bound back end on its own: exact against enumerate, own answers, no fallback."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_handmpc import ConfigError, lipm
from drake_handmpc.contact_force import FOOT_LOAD_MARGIN
from drake_handmpc.contact_planner import build_program, miqp_data, plan_contact
from drake_handmpc.contacts import ContactCandidate, rotation_from_normal, stack_candidates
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


def test_branch_and_bound_equals_enumerate_on_1000_random_instances():
    rng = np.random.default_rng(20180521)
    # Mostly small instances (the sweep stays fast), a few at Table I's largest sizes.
    sizes = [(int(rng.integers(1, 7)), int(rng.integers(1, 5))) for _ in range(988)]
    sizes += [(20, 8)] * 4 + [(40, 8)] * 2 + [(10, 16)] * 2 + [(20, 16)] * 1 + [(40, 16)] * 3
    chosen = {"qp1": 0, "qp2": 0}
    retries = 0
    disagreements = []
    for number, (N, K) in enumerate(sizes):
        candidates, delta, com, cdd, options = _random_problem(rng, N, K)
        reference, plan = _solve_both(candidates, delta, com, cdd, options)
        _assert_exact(reference, plan, candidates, delta, com, cdd, options)
        retries += plan.details["retries"]
        chosen[options["formulation"]] += plan.index is not None
        # The leaves it solved carry the candidates' exact costs; inf exactly where
        # enumerate finds no force.
        finite = np.isfinite(reference.candidate_costs)
        if not np.array_equal(np.isfinite(plan.candidate_costs), finite):
            disagreements.append(number)
        np.testing.assert_allclose(plan.candidate_costs[finite & np.isfinite(
            plan.candidate_costs)], reference.candidate_costs[finite & np.isfinite(
                plan.candidate_costs)], rtol=1e-4, atol=1e-9)
    assert len(sizes) == 1000
    # Not a vacuous sweep: both formulations choose a contact in many instances.
    assert chosen["qp1"] >= 150 and chosen["qp2"] >= 150, chosen
    assert disagreements == [], disagreements
    print(f"chosen {chosen}, retries with the tight settings {retries}")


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
                        method="branch_and_bound", max_branch_and_bound_nodes=2)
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
