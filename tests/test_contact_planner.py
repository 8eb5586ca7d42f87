"""The contact MIQP: back ends agree, metamorphic properties, empty and infeasible inputs."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from drake_handmpc import ConfigError
from drake_handmpc.contact_force import solve_contact_force
from drake_handmpc.contact_planner import (
    ContactPlannerConfig,
    gurobi_available,
    miqp_variable_count,
    plan_contact,
)
from drake_handmpc.core import lipm
from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal, stack_candidates

MASS = 62.5  # kg, the paper's robot
WALL_R = rotation_from_normal((-1.0, 0.0, 0.0))


def _instance(rng, N, K):
    """Candidates on a wall ahead (x ~ 0.5 m) tilted by up to ~20 deg, and a push toward it."""
    candidates = []
    for i in range(N):
        R = RollPitchYaw(rng.normal(size=3) * 0.3).ToRotationMatrix().matrix() @ WALL_R
        candidates.append(ContactCandidate(
            (rng.uniform(0.4, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(0.7, 1.4)), R,
            rng.uniform(0.2, 1.0), rng.uniform(60.0, 300.0), name=f"c{i}",
        ))
    ramp = np.linspace(0.4, 1.0, K)
    delta = np.column_stack([-rng.uniform(0.0, 0.05) * ramp, rng.uniform(-0.02, 0.02) * ramp])
    com = np.column_stack([np.linspace(0.0, 0.1, K), np.zeros(K), np.full(K, 0.78)])
    cdd = np.column_stack([rng.uniform(-1.0, 2.0, K), rng.uniform(-0.5, 0.5, K)])
    return candidates, delta, com, cdd


def _assert_same_choice(reference, other):
    """Same index, or (a near tie) the same cost, at relative 1e-3; both None otherwise."""
    if reference.index is None:
        assert other.index is None, other.status
        return
    assert other.index is not None, other.status
    assert other.cost == pytest.approx(reference.cost, rel=1e-3), other.status
    if other.index != reference.index:
        # Ties only: the other choice must cost the same within 1e-3.
        assert reference.candidate_costs[other.index] == pytest.approx(reference.cost, rel=1e-3)


def test_enumerate_is_the_best_of_the_single_candidate_solves():
    rng = np.random.default_rng(1)
    for _ in range(30):
        candidates, delta, com, cdd = _instance(rng, 6, 5)
        plan = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=0.8)
        costs = np.array([
            solve_contact_force(c, delta, com, cdd, mass=MASS, kappa=0.8).cost
            for c in candidates
        ])
        # The same closed form batched vs one by one: equal to rounding.
        np.testing.assert_allclose(plan.candidate_costs, costs, rtol=1e-10)
        if np.all(np.isinf(costs)):
            assert plan.index is None
        else:
            assert plan.index == int(np.argmin(costs))
            assert plan.cost == pytest.approx(costs.min(), rel=1e-12)


def test_branch_and_bound_agrees_with_enumerate_on_200_instances():
    rng = np.random.default_rng(2018)
    chosen = 0
    for _ in range(200):
        N = int(rng.choice([3, 5, 8]))
        K = int(rng.choice([2, 4, 6]))
        candidates, delta, com, cdd = _instance(rng, N, K)
        reference = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0)
        bnb = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0,
                           method="branch_and_bound")
        # Every answer is the branch-and-bound's own: no node left unsolved, no node limit.
        assert bnb.status == "bnb_optimal" and bnb.details["failures"] == 0, bnb.status
        _assert_same_choice(reference, bnb)
        chosen += reference.index is not None
    assert chosen >= 150, "the instance generator should mostly have a feasible candidate"


def test_qp2_back_ends_agree_and_beat_qp1():
    rng = np.random.default_rng(5)
    for _ in range(12):
        candidates, delta, com, cdd = _instance(rng, 3, 2)
        qp1 = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0)
        qp2 = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0, formulation="qp2")
        bnb = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0, formulation="qp2",
                           method="branch_and_bound")
        _assert_same_choice(qp2, bnb)
        # QP2 relaxes QP1 (line -> volume): never more expensive, per candidate.
        assert np.all(qp2.candidate_costs <= qp1.candidate_costs * (1 + 1e-9) + 1e-9)


@pytest.mark.skipif(not gurobi_available(), reason="gurobipy not installed (optional [gurobi])")
def test_gurobi_agrees_with_enumerate_where_the_license_allows():
    rng = np.random.default_rng(3)
    solved = 0
    for _ in range(200):
        candidates, delta, com, cdd = _instance(rng, int(rng.choice([3, 5])),
                                                int(rng.choice([2, 4])))
        reference = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0)
        other = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0, method="gurobi")
        if other.status == "skipped: license size":
            continue
        _assert_same_choice(reference, other)
        solved += 1
    assert solved >= 150


@pytest.mark.skipif(not gurobi_available(), reason="gurobipy not installed (optional [gurobi])")
def test_gurobi_reports_license_size_instead_of_failing():
    rng = np.random.default_rng(4)
    candidates, delta, com, cdd = _instance(rng, 40, 16)
    assert miqp_variable_count(40, 16, "qp1") == 40 + 640  # > 200
    plan = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0, method="gurobi")
    assert plan.index is None
    assert plan.status == "skipped: license size"


def test_gurobi_without_gurobipy_raises_naming_the_package(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "gurobipy", None)  # `import gurobipy` now fails
    candidates, delta, com, cdd = _instance(np.random.default_rng(4), 3, 4)
    with pytest.raises(ConfigError, match="gurobipy"):
        plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0, method="gurobi")
    with pytest.raises(ConfigError, match="gurobipy"):
        ContactPlannerConfig(method="gurobi").validate()


# One candidate on the README's wall (face y = 0.6 m, normal -y) level with the CoM: a
# 4 cm ZMP shift away from the wall needs 17.4 N of normal force (the README's example).
_README_K = 16


def _readme_problem(shift_y=-0.04, point=(0.0, 0.6, 1.0), normal=(0.0, -1.0, 0.0),
                    **candidate):
    wall = [ContactCandidate.from_normal(point, normal, name="mid",
                                         **{"mu": 0.8, "max_normal_force": 300.0, **candidate})]
    return (wall, np.tile([0.0, shift_y], (_README_K, 1)),
            np.tile([0.0, 0.0, 0.78], (_README_K, 1)), np.zeros((_README_K, 2)))


@pytest.mark.parametrize("method", ["enumerate", "branch_and_bound"])
@pytest.mark.parametrize("expected, problem, masks", [
    ("out of reach", {}, {"reachable": np.array([False])}),
    ("reach time: steps 0, 1, 2, 3, ... need a force before the hand arrives at step 16",
     {}, {"reach_steps": np.array([_README_K])}),
    ("force limit: steps 0, 1, 2, 3, ... need a normal force above its max_normal_force 10 N",
     {"max_normal_force": 10.0}, {}),
    ("friction cone: steps 0, 1, 2, 3, ... need a force outside its friction pyramid (mu 0.8)",
     {"shift_y": 0.04}, {}),  # toward the wall: only a pull would do
    ("foot load: steps 0, 1, 2, 3, ... need the hand to lift more than 95% of the weight",
     # A table top at p = (0, 0.3, 0.8) m (normal +z, mu 0.5): eq. 8 gives the line
     # f_y = ((0.3 - 3) f_z + m g 3) / 0.8, inside |f_y| <= 0.5 f_z only for f_z in
     # [613.1 * 3 / 3.1, 613.1 * 3 / 2.3] = [593, 800] N, above 0.95 m g = 582.5 N.
     {"shift_y": 3.0, "point": (0.0, 0.3, 0.8), "normal": (0.0, 0.0, 1.0), "mu": 0.5,
      "max_normal_force": 1e5}, {}),
])
def test_an_infeasible_plan_names_each_candidates_reason(method, expected, problem, masks):
    plan = plan_contact(*_readme_problem(**problem), mass=MASS, kappa=1.0, method=method,
                        **masks)
    assert plan.index is None
    assert expected in plan.details["candidate_reasons"]["mid"], plan.details
    assert expected in plan.reason and "'mid'" in plan.reason


def test_each_candidate_gets_its_own_reason():
    K = _README_K
    wall = [ContactCandidate.from_normal((x, 0.6, 1.0), (0.0, -1.0, 0.0), mu=0.8,
                                         max_normal_force=force, name=name)
            for x, force, name in ((-0.3, 300.0, "far"), (0.0, 10.0, "weak"),
                                   (0.3, 300.0, "late"))]
    plan = plan_contact(wall, np.tile([0.0, -0.04], (K, 1)), np.tile([0.0, 0.0, 0.78], (K, 1)),
                        np.zeros((K, 2)), mass=MASS, kappa=1.0,
                        reachable=np.array([False, True, True]),
                        reach_steps=np.array([0, 0, K]))
    reasons = plan.details["candidate_reasons"]
    assert plan.index is None and sorted(reasons) == ["far", "late", "weak"]
    assert reasons["far"].startswith("out of reach")
    assert reasons["weak"].startswith("force limit")
    assert reasons["late"].startswith("reach time")


@pytest.mark.parametrize("method", ["enumerate", "branch_and_bound"])
@pytest.mark.parametrize("formulation", ["qp1", "qp2"])
def test_returned_forces_are_in_the_cone_and_reproduce_delta_z(method, formulation):
    rng = np.random.default_rng(9)
    for _ in range(8):
        candidates, delta, com, cdd = _instance(rng, 4, 3)
        plan = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0,
                            formulation=formulation, method=method)
        if plan.index is None:
            continue
        chosen = candidates[plan.index]
        assert np.max(chosen.cone_violation(plan.forces)) <= 1e-6  # N
        p = np.tile(chosen.position, (3, 1))
        shift = lipm.delta_zmp(MASS, com, cdd, p, plan.forces)
        if formulation == "qp1":
            np.testing.assert_allclose(shift, delta, atol=1e-9)  # eq. 7 inverts eq. 8 exactly
        else:
            assert np.all(np.abs(shift - delta) <= 0.02 + 1e-9)  # within the slack box
            np.testing.assert_allclose(shift - delta, plan.s_z, atol=1e-9)


@pytest.mark.parametrize("method", ["enumerate", "branch_and_bound", pytest.param(
    "gurobi", marks=pytest.mark.skipif(not gurobi_available(), reason="gurobipy not installed"))])
def test_empty_and_all_infeasible_lists_return_none_with_a_reason(method):
    K = 3
    delta = np.tile([0.04, 0.0], (K, 1))  # needs a pull from a wall ahead: impossible
    com = np.tile([0.0, 0.0, 0.78], (K, 1))
    cdd = np.zeros((K, 2))
    empty = plan_contact([], delta, com, cdd, mass=MASS, kappa=1.0, method=method)
    assert empty.index is None and empty.reason
    assert empty.candidate_costs.shape == (0,)
    walls = [ContactCandidate((0.5, y, 1.0), WALL_R, 0.3, 200.0) for y in (-0.2, 0.0, 0.2)]
    none = plan_contact(walls, delta, com, cdd, mass=MASS, kappa=1.0, method=method)
    assert none.index is None and none.reason and none.cost == np.inf
    if method == "gurobi":
        # Gurobi reports only its choice: nothing is known of the others (nan).
        assert not np.any(np.isfinite(none.candidate_costs))
    else:
        # enumerate and the branch-and-bound both prove every candidate infeasible.
        assert np.all(np.isinf(none.candidate_costs))
    np.testing.assert_array_equal(none.forces, 0.0)


def test_raising_one_candidates_mu_never_raises_its_cost():
    rng = np.random.default_rng(17)
    for _ in range(40):
        candidates, delta, com, cdd = _instance(rng, 5, 4)
        base = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0)
        j = int(rng.integers(5))
        c = candidates[j]
        raised = list(candidates)
        raised[j] = ContactCandidate(c.position, c.rotation, c.mu + rng.uniform(0.05, 0.5),
                                     c.max_normal_force, c.name)
        more = plan_contact(raised, delta, com, cdd, mass=MASS, kappa=1.0)
        assert more.candidate_costs[j] <= base.candidate_costs[j] * (1 + 1e-12) + 1e-12
        others = np.arange(5) != j
        np.testing.assert_array_equal(more.candidate_costs[others], base.candidate_costs[others])
        assert more.cost <= base.cost * (1 + 1e-12) + 1e-12


@pytest.mark.parametrize("method", ["enumerate", "branch_and_bound"])
def test_adding_an_unreachable_or_infeasible_candidate_never_changes_the_choice(method):
    rng = np.random.default_rng(23)
    checked = 0
    for _ in range(15):
        candidates, delta, com, cdd = _instance(rng, 4, 3)
        base = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0, method=method)
        if base.index is None:
            continue
        # The cheapest conceivable candidate (generous cone, same spot as the winner),
        # but marked unreachable:
        winner = candidates[base.index]
        ideal = ContactCandidate(winner.position, winner.rotation, 5.0, 1e4, "unreachable")
        with_unreachable = plan_contact(
            [ideal, *candidates], delta, com, cdd, mass=MASS, kappa=1.0, method=method,
            reachable=np.array([False] + [True] * 4),
        )
        assert with_unreachable.index == base.index + 1
        assert with_unreachable.cost == pytest.approx(base.cost, rel=1e-9)
        # A floor point facing down can only pull the robot toward the ground: never helps.
        ceiling = ContactCandidate.from_normal((0.3, 0.0, 1.5), (0.0, 0.0, -1.0), 0.01, 50.0)
        with_infeasible = plan_contact([*candidates, ceiling], delta, com, cdd, mass=MASS,
                                       kappa=1.0, method=method)
        if np.isinf(with_infeasible.candidate_costs[-1]):
            assert with_infeasible.index == base.index
            assert with_infeasible.cost == pytest.approx(base.cost, rel=1e-9)
            checked += 1
    assert checked >= 8


def test_reach_steps_forbid_force_before_the_hand_arrives():
    candidates = [ContactCandidate((0.5, y, 1.0), WALL_R, 0.8, 200.0) for y in (-0.1, 0.1)]
    K = 4
    delta = np.zeros((K, 2))
    delta[2:, 0] = -0.03  # a shift is needed from step 2 on
    com = np.tile([0.0, 0.0, 0.78], (K, 1))
    cdd = np.zeros((K, 2))
    on_time = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0,
                           reach_steps=np.array([2, 2]))
    assert on_time.index is not None
    np.testing.assert_array_equal(on_time.forces[:2], 0.0)
    late = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0,
                        reach_steps=np.array([3, 2]))
    assert late.index == 1 and np.isinf(late.candidate_costs[0])


def test_prestacked_candidates_give_the_same_plan():
    rng = np.random.default_rng(6)
    candidates, delta, com, cdd = _instance(rng, 10, 8)
    listed = plan_contact(candidates, delta, com, cdd, mass=MASS, kappa=1.0)
    stacked = plan_contact(stack_candidates(candidates), delta, com, cdd, mass=MASS, kappa=1.0)
    assert listed.index == stacked.index
    np.testing.assert_array_equal(listed.forces, stacked.forces)


@pytest.mark.parametrize(
    "overrides, field",
    [
        (dict(delta_zmp=np.array([[np.nan, 0.0]] * 3)), "delta_zmp"),
        (dict(com_position=np.tile([0.0, 0.0, 0.78], (2, 1))), "K="),
        (dict(method="simplex"), "method"),
        (dict(formulation="qp9"), "formulation"),
        (dict(mass=-1.0), "mass"),
        (dict(reachable=np.array([True])), "reachable"),
        (dict(reach_steps=np.array([-1, 0])), "reach_steps"),
    ],
)
def test_bad_planner_inputs_raise_config_error(overrides, field):
    candidates = [ContactCandidate((0.5, y, 1.0), WALL_R, 0.8, 200.0) for y in (-0.1, 0.1)]
    arguments = dict(delta_zmp=np.zeros((3, 2)), com_position=np.tile([0.0, 0.0, 0.78], (3, 1)),
                     com_acceleration=np.zeros((3, 2)), mass=MASS, kappa=1.0)
    arguments.update(overrides)
    with pytest.raises(ConfigError, match=field):
        plan_contact(candidates, **arguments)


@pytest.mark.parametrize(
    "field, value",
    [
        ("kappa", 0.0), ("kappa", float("nan")), ("formulation", "qp3"), ("method", "cplex"),
        ("zmp_slack_bound", -0.1), ("arm_length", 0.0), ("hand_speed", -1.0),
        ("reach_delay", float("nan")), ("slack_trigger_threshold", 0.0),
        ("release_threshold", 0.5), ("max_branch_and_bound_nodes", 0),
    ],
)
def test_planner_config_validate_names_the_field(field, value):
    ContactPlannerConfig().validate()
    config = ContactPlannerConfig(**{field: value})
    with pytest.raises(ConfigError, match=field):
        config.validate()


def test_bench_miqp_quick_run_writes_its_outputs(tmp_path, capsys):
    import argparse
    import json

    from drake_handmpc.experiments import bench_miqp

    parser = argparse.ArgumentParser()
    bench_miqp.add_arguments(parser)
    args = parser.parse_args(["--out", str(tmp_path), "--instances", "1", "--repeats", "2",
                              "--bnb-repeats", "1", "--methods", "enumerate,branch_and_bound"])
    assert bench_miqp.run(args) == 0
    record = json.loads((tmp_path / "results.json").read_text())
    assert len(record["cells"]) == 12
    for cell in record["cells"]:
        assert cell["paper_gurobi_ms"] == bench_miqp.PAPER_TABLE_MS[cell["K"]][cell["N_c"]]
        for info in cell["methods"].values():
            assert info["median_ms"] > 0 and info["agree_with_enumerate"] == info["instances"]
            assert info["own"] == info["instances"]
            assert info["fallbacks"] == info["raises"] == info["incomplete"] == 0
    assert (tmp_path / "table.csv").read_text().count("\n") == 1 + 12 * 2
    assert (tmp_path / "bench_miqp.png").stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "paper" in printed
    assert "target" not in printed and "missed" not in printed  # aims are explained where printed
    assert "aim of" not in printed or "Stage-1 tick" in printed
