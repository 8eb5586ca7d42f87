"""QP1 and QP2 hand forces against brute force, a second QP solver and Newton-Euler (eq. 7)."""

import newton_euler  # tests/newton_euler.py
import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from drake_handmpc import ConfigError
from drake_handmpc.contact_force import (
    FOOT_LOAD_MARGIN,
    force_line,
    qp1_closed_form,
    qp2_step_matrices,
    solve_contact_force,
    vertical_force_bounds,
)
from drake_handmpc.core import lipm
from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal
from drake_handmpc.core.lipm import GRAVITY

MASS = 62.5  # kg, the paper's robot
CAP = (1.0 - FOOT_LOAD_MARGIN) * MASS * GRAVITY  # largest upward hand force, N
CONE_TOL = 1e-6  # N, the tolerance on every returned force


def _random_case(rng, K, tilt=0.4):
    """A wall candidate ahead (+x) tilted randomly, and a push-like Delta Z toward the wall."""
    base = rotation_from_normal((-1.0, 0.0, 0.0))
    R = RollPitchYaw(rng.normal(size=3) * tilt).ToRotationMatrix().matrix() @ base
    candidate = ContactCandidate(
        (rng.uniform(0.35, 0.6), rng.uniform(-0.5, 0.5), rng.uniform(0.7, 1.4)), R,
        rng.uniform(0.1, 1.0), rng.uniform(60.0, 300.0),
    )
    delta = np.column_stack([rng.uniform(-0.05, 0.01, K), rng.uniform(-0.03, 0.03, K)])
    com = np.column_stack([rng.uniform(-0.05, 0.1, K), rng.uniform(-0.05, 0.05, K),
                           np.full(K, 0.78)])
    cdd = rng.uniform(-2.0, 2.0, (K, 2))
    return candidate, delta, com, cdd


def _cone_violation(candidate, forces):
    return np.max(candidate.cone_violation(forces))


def _brute_force_qp1(candidate, delta, com, cdd, kappa, samples=20001):
    """Dense grid on world f_z over the pyramid's f_z range: per-step min cost or inf."""
    lo, hi = candidate.vertical_force_range()
    grid = np.linspace(lo, min(hi, CAP), samples)
    a, o = force_line(candidate.position[None], delta, com, cdd, MASS)
    costs = []
    for k in range(delta.shape[0]):
        forces = np.column_stack([a[0, k, 0] * grid + o[0, k, 0], a[0, k, 1] * grid + o[0, k, 1],
                                  grid])
        inside = candidate.cone_violation(forces) <= 0.0
        cost = newton_euler.force_cost(forces, candidate.rotation, kappa)
        costs.append(np.min(cost[inside]) if np.any(inside) else np.inf)
    # Curvature of the 1-D cost in f_z, per step: |R^T d|_w^2 with d = (a_x, a_y, 1).
    d = np.concatenate([a[0], np.ones((delta.shape[0], 1))], axis=1) @ candidate.rotation
    curvature = d[:, 0] ** 2 + d[:, 1] ** 2 + kappa * d[:, 2] ** 2
    return np.array(costs), grid[1] - grid[0], curvature


def test_qp1_closed_form_matches_dense_grid():
    rng = np.random.default_rng(2018)
    checked = 0
    for _ in range(40):
        candidate, delta, com, cdd = _random_case(rng, 3)
        result = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=0.5)
        brute, h, curvature = _brute_force_qp1(candidate, delta, com, cdd, 0.5)
        for k in range(3):
            if np.isfinite(brute[k]):
                assert result.feasible[k]
                # The closed form can only be better than any grid point...
                assert result.step_costs[k] <= brute[k] * (1 + 1e-12) + 1e-9
                # ...and the grid's best point is within one spacing h of the optimum
                # z*, where the cost c(z) = A (z - z0)^2 + c0 rises by at most
                # |c'(z*)| h + A h^2 <= 2 sqrt(A c*) h + A h^2.
                A, best = curvature[k], result.step_costs[k]
                bound = 2.0 * np.sqrt(A * best) * h + A * h * h
                assert brute[k] - best <= bound + 1e-9
                checked += 1
            elif result.feasible[k]:
                # Only a feasible interval thinner than the grid spacing may be missed.
                a, o = force_line(candidate.position[None], delta, com, cdd, MASS)
                *_, lower, upper = qp1_closed_form(
                    candidate.rotation[None], np.array([candidate.mu]),
                    np.array([candidate.max_normal_force]), a, o, 0.5, CAP,
                )
                assert upper[0, k] - lower[0, k] < h
    assert checked >= 30  # the sample exercises feasible steps


def _qp1_clarabel(candidate, delta_k, com_k, cdd_k, kappa):
    """QP1 posed on the full 3-D force with eq. 8 as equality rows, solved by Clarabel."""
    a, o = force_line(candidate.position[None], delta_k[None], com_k[None], cdd_k[None], MASS)
    prog = MathematicalProgram()
    f = prog.NewContinuousVariables(3, "f")
    prog.AddLinearEqualityConstraint(
        np.array([[1.0, 0.0, -a[0, 0, 0]], [0.0, 1.0, -a[0, 0, 1]]]), o[0, 0], f
    )
    A_W, b = candidate.friction_pyramid_world()
    prog.AddLinearConstraint(A_W, np.full(6, -np.inf), b, f)
    prog.AddLinearConstraint(f[2] <= CAP)
    Q = candidate.rotation @ np.diag([1.0, 1.0, kappa]) @ candidate.rotation.T
    prog.AddQuadraticCost(2.0 * Q, np.zeros(3), f, is_convex=True)
    result = ClarabelSolver().Solve(prog)
    if not result.is_success():
        return np.inf, None
    return result.get_optimal_cost(), result.GetSolution(f)


def test_qp1_matches_a_generic_qp_solver():
    rng = np.random.default_rng(7)
    compared = 0
    for _ in range(60):
        candidate, delta, com, cdd = _random_case(rng, 2)
        result = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=1.3)
        for k in range(2):
            cost, force = _qp1_clarabel(candidate, delta[k], com[k], cdd[k], 1.3)
            if result.feasible[k] and np.isfinite(cost):
                # Clarabel's default tolerances are 1e-8 relative: 1e-5 relative is safe.
                assert result.step_costs[k] == pytest.approx(cost, rel=1e-5, abs=1e-6)
                # Forces of ~1e2 N to Clarabel's 1e-8 relative accuracy: 1e-3 N is loose.
                np.testing.assert_allclose(result.forces[k], force, atol=1e-3)
                compared += 1
            else:
                # Disagreement only on a feasibility knife edge is not acceptable here:
                # both must say infeasible.
                assert not result.feasible[k] and not np.isfinite(cost)
    assert compared >= 40


@pytest.mark.parametrize("formulation, method", [("qp1", "daqp"), ("qp2", "daqp"),
                                                 ("qp2", "enumerate")])
def test_every_returned_force_is_in_the_cone_and_reproduces_delta_z(formulation, method):
    rng = np.random.default_rng(99)
    feasible_steps = 0
    for _ in range(60):
        candidate, delta, com, cdd = _random_case(rng, 4)
        result = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=1.0,
                                     formulation=formulation, qp2_method=method)
        assert np.all(np.isfinite(result.forces))
        assert _cone_violation(candidate, result.forces) <= CONE_TOL
        assert np.all(result.forces[:, 2] <= CAP + CONE_TOL)
        ok = result.feasible
        feasible_steps += ok.sum()
        p = np.tile(candidate.position, (4, 1))
        achieved = lipm.delta_zmp(MASS, com, cdd, p, result.forces)
        np.testing.assert_allclose(result.zmp_shift, achieved, atol=1e-12)
        if formulation == "qp1":
            # Eq. 8 inverted by eq. 7: exact up to float64 rounding of ~1e3 N forces.
            np.testing.assert_allclose(achieved[ok], delta[ok], atol=1e-9)
        else:
            # The McCormick envelope is tight in force space, so the achieved shift lies
            # in the box |S*| <= 0.02 m; daqp's primal tolerance 1e-10 adds ~1e-12 m.
            assert np.all(np.abs(achieved[ok] - delta[ok]) <= 0.02 + 1e-9)
        np.testing.assert_array_equal(result.forces[~ok], 0.0)
    assert feasible_steps >= 60


def test_qp2_force_map_derived_from_eq8_satisfies_newton_euler():
    # f = M x + e with W = S f_z exactly must shift the ZMP by DZ + S (eq. 7); the
    # paper's printed sign (+S f_z / p_z) does not.
    rng = np.random.default_rng(12)
    for _ in range(200):
        candidate, delta, com, cdd = _random_case(rng, 1)
        lo, hi = vertical_force_bounds(candidate.rotation[None], np.array([candidate.mu]),
                                       np.array([candidate.max_normal_force]), CAP)
        a, o = force_line(candidate.position[None], delta, com, cdd, MASS)
        qp = qp2_step_matrices(candidate.rotation, candidate.mu, candidate.max_normal_force,
                               a[0, 0], o[0, 0], candidate.position[2], MASS, 1.0, 0.02,
                               lo[0], hi[0])
        f_z = rng.uniform(-150.0, 150.0)
        s = rng.uniform(-0.02, 0.02, 2)
        x = np.concatenate([[f_z], s, s * f_z])
        force = qp["M"] @ x + qp["e"]
        achieved = lipm.delta_zmp(MASS, com, cdd, candidate.position[None], force[None])[0]
        np.testing.assert_allclose(achieved, delta[0] + s, atol=1e-10)
        printed = force.copy()
        printed[:2] += 2.0 * s * f_z / candidate.position[2]  # flip the S f_z term's sign
        wrong = lipm.delta_zmp(MASS, com, cdd, candidate.position[None], printed[None])[0]
        if abs(f_z) > 10.0:
            assert np.max(np.abs(wrong - delta[0] - s)) > 1e-5


def _qp2_clarabel(qp):
    """The literal 5-variable McCormick QP2 solved by Clarabel through Drake."""
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(5, "x")
    prog.AddBoundingBoxConstraint(qp["blower"][:5], qp["bupper"][:5], x)
    rows = qp["A"].shape[0]
    prog.AddLinearConstraint(qp["A"], np.full(rows, -np.inf), qp["bupper"][5:], x)
    prog.AddQuadraticCost(qp["H"], qp["f"], x, is_convex=True)
    result = ClarabelSolver().Solve(prog)
    return result


def test_qp2_daqp_matches_enumeration_and_clarabel():
    rng = np.random.default_rng(31)
    compared = clarabel_compared = 0
    for trial in range(100):
        candidate, delta, com, cdd = _random_case(rng, 3, tilt=1.0)
        by_daqp = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=0.7,
                                      formulation="qp2")
        by_enum = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=0.7,
                                      formulation="qp2", qp2_method="enumerate")
        np.testing.assert_array_equal(by_daqp.feasible, by_enum.feasible)
        ok = by_daqp.feasible
        compared += ok.sum()
        # Same convex QP, two exact methods: agree to daqp's tolerances (1e-10 primal).
        np.testing.assert_allclose(by_daqp.step_costs[ok], by_enum.step_costs[ok],
                                   rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(by_daqp.forces[ok], by_enum.forces[ok], atol=1e-4)
        if trial < 30:
            lo, hi = vertical_force_bounds(candidate.rotation[None], np.array([candidate.mu]),
                                           np.array([candidate.max_normal_force]), CAP)
            a, o = force_line(candidate.position[None], delta, com, cdd, MASS)
            for k in range(3):
                qp = qp2_step_matrices(candidate.rotation, candidate.mu,
                                       candidate.max_normal_force, a[0, k], o[0, k],
                                       candidate.position[2], MASS, 0.7, 0.02, lo[0], hi[0])
                result = _qp2_clarabel(qp)
                assert result.is_success() == bool(ok[k])
                if ok[k]:
                    # Evaluate the true cost at Clarabel's force (the QP's objective drops
                    # the constant h'Wh); Clarabel's 1e-8 gaps on costs up to ~1e4 N^2.
                    x = result.GetSolution()
                    force = qp["M"] @ x + qp["e"]
                    cost = newton_euler.force_cost(force, candidate.rotation, 0.7)
                    assert cost == pytest.approx(by_enum.step_costs[k], rel=1e-5, abs=1e-5)
                    clarabel_compared += 1
    assert compared >= 100 and clarabel_compared >= 20


def test_qp2_force_lands_the_zmp_in_the_slack_box_by_newton_euler():
    """The ZMP each QP2 force really gives, by moment balance about the ground
    (tests/newton_euler.py, not eq. 3/7/8), lies within the slack bound s of the requested
    Delta Z, and the reported relaxation error is the force-space distance between that
    shift and the solver's own Delta Z + S_z.

    Fails if QP2's force map is wrong (a sign flip of its m g S_z / p_z column moves the
    ZMP out of the box), if a McCormick row is looser than the envelope (the ZMP leaves the
    box), or if ``relaxation_force_error_n`` is not |W - S_z f_z| / p_z (a flipped sign, a
    dropped 1 / p_z)."""
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(30):
        candidate, delta, com, cdd = _random_case(rng, 4)
        result = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=1.0,
                                     formulation="qp2")
        ok = np.flatnonzero(result.feasible)
        if ok.size == 0:
            continue
        gaps = []
        for k in ok:
            force = result.forces[k]
            shift = newton_euler.zmp_shift(MASS, com[k], cdd[k], candidate.position, force)
            # Physical: the ZMP lands in the box |Z - (Z_lipm + Delta Z)| <= s = 0.02 m
            # (1e-9 m: daqp's 1e-10 N primal tolerance over m g - f_z >= 30 N).
            assert np.all(np.abs(shift - delta[k]) <= 0.02 + 1e-9), (shift, delta[k])
            # A force error e moves the ZMP by p_z e / (m g - f_z) (the moment balance is
            # linear in f_xy): the gap between the shift and Delta Z + S_z, back in newtons.
            gap = np.abs(shift - delta[k] - result.s_z[k]) * (
                MASS * GRAVITY - force[2]) / candidate.position[2]
            gaps.append(np.linalg.norm(gap))
            checked += 1
        # Two routes to one number: round-off of O(100 N) forces, 1e-8 N.
        assert result.relaxation_force_error_n == pytest.approx(max(gaps), abs=1e-8)
        assert np.all(np.abs(result.s_z) <= 0.02 + 1e-9)
    assert checked >= 40


def test_qp2_never_costs_more_than_qp1_and_equals_it_without_slack():
    rng = np.random.default_rng(8)
    for _ in range(40):
        candidate, delta, com, cdd = _random_case(rng, 4)
        qp1 = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=1.0)
        qp2 = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=1.0,
                                  formulation="qp2", qp2_method="enumerate")
        tight = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=1.0,
                                    formulation="qp2", qp2_method="enumerate",
                                    zmp_slack_bound=0.0)
        # QP2's feasible set contains QP1's line: superset, lower cost.
        assert np.all(qp2.feasible[qp1.feasible])
        assert np.all(qp2.step_costs <= qp1.step_costs * (1 + 1e-9) + 1e-9)
        np.testing.assert_array_equal(tight.feasible, qp1.feasible)
        ok = qp1.feasible
        np.testing.assert_allclose(tight.step_costs[ok], qp1.step_costs[ok], rtol=1e-7,
                                   atol=1e-7)


def test_zero_delta_z_needs_no_force():
    candidate = ContactCandidate.from_normal((0.5, 0.0, 1.0), (-1, 0, 0), 0.5, 100.0)
    zeros = np.zeros((3, 2))
    com = np.tile([0.0, 0.0, 0.78], (3, 1))
    for formulation in ("qp1", "qp2"):
        result = solve_contact_force(candidate, zeros, com, zeros, mass=MASS, kappa=1.0,
                                     formulation=formulation)
        assert result.success and result.cost == 0.0
        np.testing.assert_allclose(result.forces, 0.0, atol=1e-9)


def test_infeasible_step_gets_zero_force_and_makes_the_result_infeasible():
    # A wall ahead (normal -x) can only push the robot back (f_x < 0); Delta Z_x = +0.04 m
    # at height 1 m needs f_x ~ +24 N at f_z = 0: a pull, outside the cone.
    candidate = ContactCandidate.from_normal((0.5, 0.0, 1.0), (-1, 0, 0), 0.3, 200.0)
    delta = np.array([[-0.03, 0.0], [0.04, 0.0], [-0.02, 0.0]])
    com = np.tile([0.0, 0.0, 0.78], (3, 1))
    result = solve_contact_force(candidate, delta, com, np.zeros((3, 2)), mass=MASS, kappa=1.0)
    np.testing.assert_array_equal(result.feasible, [True, False, True])
    np.testing.assert_array_equal(result.forces[1], 0.0)
    assert not result.success and result.cost == np.inf
    assert np.isfinite(result.feasible_cost) and result.feasible_cost > 0.0
    assert np.isinf(result.step_costs[1])


def test_raising_mu_never_raises_the_cost():
    rng = np.random.default_rng(21)
    for _ in range(40):
        candidate, delta, com, cdd = _random_case(rng, 3)
        wider = ContactCandidate(candidate.position, candidate.rotation, candidate.mu * 1.5,
                                 candidate.max_normal_force)
        for formulation in ("qp1", "qp2"):
            base = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=1.0,
                                       formulation=formulation, qp2_method="enumerate")
            more = solve_contact_force(wider, delta, com, cdd, mass=MASS, kappa=1.0,
                                       formulation=formulation, qp2_method="enumerate")
            # A wider cone is a superset: cost can only drop (rounding slack 1e-9).
            assert np.all(more.step_costs <= base.step_costs * (1 + 1e-9) + 1e-9)


@pytest.mark.parametrize(
    "overrides, field",
    [
        (dict(delta_zmp=np.array([[np.nan, 0.0], [0.0, 0.0]])), "delta_zmp"),
        (dict(delta_zmp=np.zeros((3, 2))), "K="),
        (dict(delta_zmp=np.zeros((0, 2)), com_position=np.zeros((0, 3)),
              com_acceleration=np.zeros((0, 2))), "K=0"),
        (dict(com_acceleration=np.zeros((1, 2))), "com_acceleration"),
        (dict(com_position=np.array([[0.0, 0.0, 0.78], [0.0, 0.0, -0.1]])), "c_z"),
        (dict(mass=0.0), "mass"),
        (dict(kappa=-1.0), "kappa"),
        (dict(kappa=np.nan), "kappa"),
        (dict(formulation="qp3"), "formulation"),
        (dict(zmp_slack_bound=-0.01), "zmp_slack_bound"),
        (dict(candidate="wall"), "candidate"),
    ],
)
def test_bad_inputs_raise_config_error_naming_the_field(overrides, field):
    arguments = dict(
        candidate=ContactCandidate.from_normal((0.5, 0.0, 1.0), (-1, 0, 0), 0.5, 100.0),
        delta_zmp=np.zeros((2, 2)), com_position=np.tile([0.0, 0.0, 0.78], (2, 1)),
        com_acceleration=np.zeros((2, 2)), mass=MASS, kappa=1.0,
    )
    arguments.update(overrides)
    candidate = arguments.pop("candidate")
    with pytest.raises(ConfigError, match=field):
        solve_contact_force(candidate, **arguments)


def test_fast_in_contact_path_matches_the_reference_solver():
    from drake_handmpc.contact_force import Qp1ContactForce

    rng = np.random.default_rng(41)
    for _ in range(40):
        candidate, delta, com, cdd = _random_case(rng, 6, tilt=1.0)
        reference = solve_contact_force(candidate, delta, com, cdd, mass=MASS, kappa=0.6)
        forces, feasible, cost = Qp1ContactForce(candidate, MASS, 0.6).solve(delta, com, cdd)
        np.testing.assert_array_equal(feasible, reference.feasible)
        # Two algebraically equal closed forms (surface frame vs world rows): rounding only.
        np.testing.assert_allclose(forces, reference.forces, rtol=1e-9, atol=1e-9)
        if reference.success:
            assert cost == pytest.approx(reference.cost, rel=1e-9, abs=1e-9)
        else:
            assert cost == np.inf
