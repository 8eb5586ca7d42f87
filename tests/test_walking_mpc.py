"""Stage-1 walking MPC: validation, the plan against independent computations, fallbacks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from drake_handmpc.core.config import GaitConfig, MpcConfig, PushConfig, RobotConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY, discrete_lipm
from drake_handmpc.walking.lipm_mpc import WalkingMpc
from drake_handmpc.walking.lipm_qp import _VIRTUAL_FOOTSTEP_WEIGHT as VIRTUAL_FOOTSTEP_WEIGHT
from drake_handmpc.walking.plan import Footholds, NoStepHalfPlane

# Solvers stop at ~1e-9 (daqp) and polish (OSQP); 1e-6 m leaves margin for both.
SOLVER_TOLERANCE_M = 1e-6
# Walking in place: the quadratic slack penalty (1e6) against the footstep
# regularization leaves S = multiplier / weight, ~5e-7 m measured; 1e-5 m is
# "zero" with 20x margin while any real need for slack is millimetres or more.
ZERO_SLACK_M = 1e-5


@pytest.fixture(scope="module")
def mpc():
    return WalkingMpc()


def rest_state():
    return np.zeros((3, 2))


def run_loop(mpc, duration_s, velocity=(0.0, 0.0), kick=None, reach_delay_steps=4):
    """Closed loop on the MPC's own discrete model; ``kick = (time_s, dv_xy)`` adds velocity."""
    footholds = mpc.initial_footholds()
    state = rest_state()
    plan = None
    plans = []
    T = mpc.period_s
    for tick in range(int(round(duration_s / T))):
        t = tick * T
        if plan is not None:
            for step in plan.footsteps:
                if abs(step.touchdown_time_s - t) < 1e-9:
                    footholds = footholds.with_foot(step.side, step.position_xy)
        plan = mpc.solve(t, state, footholds, reach_delay_steps, velocity, plan)
        plans.append(plan)
        state = plan.com_state_at(t + T)[:, :2]
        if kick is not None and abs(t - kick[0]) < 1e-9:
            state[1] += np.asarray(kick[1], dtype=float)
    return plans


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"mpc": MpcConfig(period_s=0.0)}, "mpc.period_s=0.0"),
        ({"mpc": MpcConfig(period_s=-0.1)}, "mpc.period_s=-0.1"),
        ({"mpc": MpcConfig(horizon_steps=0)}, "mpc.horizon_steps=0"),
        ({"robot": RobotConfig(mass_kg=0.0)}, "robot.mass_kg=0.0"),
        ({"robot": RobotConfig(com_height_m=-0.78)}, "robot.com_height_m=-0.78"),
        ({"robot": RobotConfig(mass_kg=float("nan"))}, "robot.mass_kg=nan"),
        ({"gait": GaitConfig(single_support_s=1.05)}, "gait.single_support_s=1.05"),
        ({"gait": GaitConfig(double_support_s=-0.1)}, "gait.double_support_s=-0.1"),
        ({"gait": GaitConfig(single_support_s=2.0)}, "horizon"),
        ({"gait": GaitConfig(first_stance_side="middle")}, "gait.first_stance_side='middle'"),
        ({"gait": GaitConfig(min_step_width_m=0.5)}, "gait.max_step_width_m=0.4"),
        # An empty polygon (zero scale or zero foot) and an inverted one (negative size).
        ({"mpc": MpcConfig(support_polygon_scale=0.0)}, "mpc.support_polygon_scale=0.0"),
        ({"mpc": MpcConfig(support_polygon_scale=-0.1)}, "mpc.support_polygon_scale=-0.1"),
        ({"robot": RobotConfig(foot_length_m=0.0)}, "robot.foot_length_m=0.0"),
        ({"robot": RobotConfig(foot_width_m=-0.12)}, "robot.foot_width_m=-0.12"),
        ({"mpc": MpcConfig(solver="gurobi")}, "mpc.solver='gurobi'"),
        ({"no_step_half_planes": [NoStepHalfPlane((0.0, 0.0), 1.0)]},
         "no_step_half_planes[0].normal_xy"),
        ({"no_step_half_planes": [NoStepHalfPlane((1.0, 0.0), 0.5)]},
         "violates no_step_half_planes[0]"),
        ({"initial_footholds": Footholds(np.array([np.nan, 0.1]), np.array([0.0, -0.1]))},
         "initial_footholds.left_xy"),
    ],
)
def test_bad_configuration_raises_naming_the_field(kwargs, fragment):
    with pytest.raises(ConfigError) as error:
        WalkingMpc(**kwargs)
    assert fragment in str(error.value)


@pytest.mark.parametrize(
    "change, fragment",
    [
        ({"com_state": np.array([[np.nan, 0.0], [0.0, 0.0], [0.0, 0.0]])}, "com_state"),
        ({"reach_delay_steps": 17}, "reach_delay_steps=17"),
        ({"reach_delay_steps": -1}, "reach_delay_steps=-1"),
        ({"reach_delay_steps": 2.5}, "reach_delay_steps=2.5"),
        ({"time_s": 0.05}, "time_s=0.05"),
        ({"time_s": float("nan")}, "time_s=nan"),
        ({"velocity_command_xy": (np.inf, 0.0)}, "velocity_command_xy"),
        ({"footholds": Footholds(np.array([0.0, np.nan]), np.array([0.0, -0.1]))},
         "footholds.left_xy"),
    ],
)
def test_bad_solve_input_raises_before_the_solver(mpc, change, fragment):
    arguments = {"time_s": 0.0, "com_state": rest_state(),
                 "footholds": mpc.initial_footholds(), "reach_delay_steps": 4}
    arguments.update(change)
    with pytest.raises(ConfigError) as error:
        mpc.solve(**arguments)
    assert fragment in str(error.value)


@pytest.mark.parametrize("schema, text, prefix", [
    (RobotConfig, "mass_kg: .nan", "robot.mass_kg=nan"),
    (GaitConfig, "single_support_s: -1.0", "gait.single_support_s=-1.0"),
    (MpcConfig, "horizon_steps: 0", "mpc.horizon_steps=0"),
    (PushConfig, "duration_s: -0.1", "push.duration_s=-0.1"),
])
def test_configs_load_from_yaml_and_validation_names_the_field(schema, text, prefix):
    from pydrake.common.yaml import yaml_load_typed

    assert yaml_load_typed(schema=schema, data="{}") == schema()  # all fields default
    loaded = yaml_load_typed(schema=schema, data=text)  # the loader accepts bad values
    with pytest.raises(ConfigError, match=prefix.replace(".", r"\.")):
        loaded.validate()
    overridden = yaml_load_typed(schema=MpcConfig, data="period_s: 0.05\nsolver: osqp")
    assert overridden.validate().period_s == 0.05 and overridden.solver == "osqp"


def test_push_config_validation_and_direction():
    with pytest.raises(ConfigError, match="push.force_n=-1.0"):
        PushConfig(force_n=-1.0).validate()
    with pytest.raises(ConfigError, match="push.direction"):
        PushConfig(direction=[0.0, 0.0]).validate()
    # 3-4-5 triangle: 10 N along (3, 4) is (6, 8, 0) N.
    np.testing.assert_allclose(PushConfig(force_n=10.0, direction=[3.0, 4.0]).force_vector(),
                               [6.0, 8.0, 0.0], atol=1e-12)


# --------------------------------------------------------- the plan vs by hand
def test_plan_com_matches_step_by_step_integration_of_its_jerk(mpc):
    """Independent of the prediction matrices: integrate x+ = A x + B u per axis."""
    rng = np.random.default_rng(7)
    state = np.array([[0.0, 0.02], [0.05, 0.1], [0.0, 0.0]])
    plan = mpc.solve(0.0, state, mpc.initial_footholds(), 4)
    assert not plan.failed
    A, B = discrete_lipm(mpc.period_s)
    h = mpc.robot.com_height_m
    for axis in range(2):
        x = state[:, axis].copy()
        for k in range(mpc.horizon_steps):
            x = A @ x + B * plan.com_jerk_xy[k, axis]
            # Loose only by float rounding over 16 steps.
            assert plan.com_position[k, axis] == pytest.approx(x[0], abs=1e-12)
            assert plan.com_velocity[k, axis] == pytest.approx(x[1], abs=1e-12)
            assert plan.com_acceleration[k, axis] == pytest.approx(x[2], abs=1e-12)
            assert plan.zmp[k, axis] == pytest.approx(x[0] - h * x[2] / GRAVITY, abs=1e-12)
    # com_state_at interpolates the same cubic: at a random time inside step 3.
    tau = float(rng.uniform(0.0, mpc.period_s))
    x = plan.com_position[2, 0], plan.com_velocity[2, 0], plan.com_acceleration[2, 0]
    u = plan.com_jerk_xy[3, 0]
    expected = x[0] + x[1] * tau + x[2] * tau**2 / 2 + u * tau**3 / 6
    assert plan.com_state_at(3 * mpc.period_s + tau)[0, 0] == pytest.approx(expected, abs=1e-12)
    assert np.all(plan.com_position[:, 2] == h)


def test_constraints_hold_on_the_plan(mpc):
    """ZMP + S inside the conservative box of the foot the gait rules assign, by hand."""
    plans = run_loop(mpc, 6.0)
    half = 0.5 * 0.1 * np.array([0.22, 0.12])  # foot 0.22 x 0.12 m scaled by 0.1
    for plan in plans:
        assert not plan.failed
        inside = plan.zmp + plan.slack
        assert np.all(inside >= plan.zmp_lower - SOLVER_TOLERANCE_M)
        assert np.all(inside <= plan.zmp_upper + SOLVER_TOLERANCE_M)
        # Every region is at least one conservative box (wider only while standing).
        assert np.all(plan.zmp_upper - plan.zmp_lower >= 2 * half - 1e-12)
    # Tick 15 (t = 1.5 s): single support on footstep 0, the left foot at
    # (0, 0.1), until footstep 1 lands at t = 2.0 s (initial double support
    # 1.0 s, then single support 1.0 s): samples 1..4 are bounded by the left box.
    plan = plans[15]
    assert plan.stance_side == "left" and not plan.in_double_support
    np.testing.assert_allclose(plan.support_center_xy[:5], [[0.0, 0.1]] * 5, atol=1e-12)
    np.testing.assert_allclose(plan.zmp_upper[:5] - plan.zmp_lower[:5], [2 * half] * 5,
                               atol=1e-12)
    # Sample at t = 2.0 (double support) still uses the left box; 2.1 uses footstep 1.
    np.testing.assert_allclose(plan.support_center_xy[4], [0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(plan.support_center_xy[5], plan.footsteps[0].position_xy,
                               atol=1e-12)
    # Footstep limits relative to the stance foot: right foot 0.15..0.4 m to the right.
    step = plan.footsteps[0]
    assert step.side == "right"
    assert step.liftoff_time_s == pytest.approx(1.0) and step.touchdown_time_s == pytest.approx(2.0)
    assert 0.15 - 1e-9 <= 0.1 - step.position_xy[1] <= 0.4 + 1e-9
    assert abs(step.position_xy[0]) <= 0.3 + 1e-9


def test_walking_in_place_needs_no_slack(mpc):
    plans = run_loop(mpc, 10.0)
    assert not any(plan.failed for plan in plans)
    assert max(np.max(np.abs(plan.slack)) for plan in plans) < ZERO_SLACK_M
    # Every plan ends capturable with the terminal constraint as a hard one.
    half = 0.5 * 0.1 * np.array([0.22, 0.12])
    for plan in plans:
        assert plan.status == "solved"
        held = plan.terminal_capture_point_xy + plan.slack[-1] - plan.virtual_footstep_xy
        assert np.all(np.abs(held) <= half + SOLVER_TOLERANCE_M)


def test_terminal_constraint_asks_for_slack_early_when_the_wall_blocks_the_steps():
    """A lateral kick toward a no-step half-plane: with the terminal constraint the
    plan needs slack from step N_D on, at once; without it the slack stays near the
    penalty residue (the horizon end hides the fall)."""
    wall = NoStepHalfPlane((0.0, -1.0), -0.30)  # feet at y <= 0.3 m
    state = np.array([[0.0, 0.09], [0.0, 0.15], [0.0, 0.0]])  # 0.15 m/s toward the wall
    footholds = Footholds(np.array([0.0, 0.1]), np.array([0.0, -0.1]))
    delay = 4
    with_terminal = WalkingMpc(no_step_half_planes=[wall]).solve(1.5, state, footholds, delay)
    without = WalkingMpc(mpc=MpcConfig(terminal="none"),
                         no_step_half_planes=[wall]).solve(1.5, state, footholds, delay)
    assert not with_terminal.failed and not without.failed
    assert with_terminal.status == "solved"  # capturable: the hard terminal constraint
    assert np.all(with_terminal.slack[:delay] == 0.0)
    # Toward +y the hand must shift the ZMP by S < 0. Measured: -0.41 m at step
    # N_D with the terminal constraint, -1.7 mm without (fading to 0 by the end).
    assert with_terminal.slack[delay, 1] < -0.1
    assert np.max(np.abs(without.slack)) < 1e-2
    assert np.all(with_terminal.virtual_footstep_xy[1] <= 0.3 + SOLVER_TOLERANCE_M)


def test_daqp_and_osqp_agree_on_the_plans():
    daqp = WalkingMpc(mpc=MpcConfig(solver="daqp"))
    osqp = WalkingMpc(mpc=MpcConfig(solver="osqp"))
    # A lateral kick mid single support makes footsteps adapt and constraints bind.
    plans = run_loop(daqp, 5.0, kick=(2.6, (0.0, 0.1)))
    for plan in plans:
        left, right = plan.stance_position_xy, plan.other_foot_position_xy
        if plan.stance_side == "right":
            left, right = right, left
        twin = osqp.solve(plan.start_time_s, plan.initial_com_state[:, :2],
                          Footholds(left, right), plan.reach_delay_steps)
        assert not twin.failed
        # OSQP at eps 1e-5 plus polishing; 1e-5 m is well under any physical scale.
        np.testing.assert_allclose(twin.zmp, plan.zmp, atol=1e-5)
        np.testing.assert_allclose(twin.com_position, plan.com_position, atol=1e-5)
        assert len(twin.footsteps) == len(plan.footsteps)
        for a, b in zip(twin.footsteps, plan.footsteps, strict=True):
            np.testing.assert_allclose(a.position_xy, b.position_xy, atol=1e-5)


# ------------------------------------------------------------------- slack
def blocked_state(mpc):
    """A state at t = 2.7 s with a forward CoM velocity a wall stops the feet from catching."""
    return np.array([[0.0, -0.03], [0.8, 0.1], [0.0, 0.0]])


def test_slack_is_the_zmp_shift_and_respects_reach_delay():
    """Delta Z = S: Z_lipm + S is inside the box while Z_lipm alone is outside."""
    wall = NoStepHalfPlane((-1.0, 0.0), -0.1)  # feet at x <= 0.1 m
    mpc = WalkingMpc(no_step_half_planes=[wall])
    footholds = Footholds(np.array([0.0, 0.1]), np.array([0.0, -0.085]))
    # t = 2.7 s: single support on the right foot (footstep 1 landed at 2.0 s).
    for delay in (0, 3, 8):
        plan = mpc.solve(2.7, blocked_state(mpc), footholds, delay)
        assert not plan.failed
        assert plan.stance_side == "right"
        assert np.all(plan.slack[:delay] == 0.0)
        # 0.5 mm: 50x the zero-slack tolerance. Forward momentum with the feet
        # held back needs a ZMP ahead of the box: S_x < 0, a backward shift.
        assert np.min(plan.slack[delay:, 0]) < -5e-4
        assert plan.slack[delay, 0] < -5e-4
        shifted = plan.zmp + plan.slack
        assert np.all(shifted >= plan.zmp_lower - SOLVER_TOLERANCE_M)
        assert np.all(shifted <= plan.zmp_upper + SOLVER_TOLERANCE_M)
        outside = (plan.zmp < plan.zmp_lower - 1e-3) | (plan.zmp > plan.zmp_upper + 1e-3)
        assert outside.any()
        for step in plan.footsteps:
            assert step.position_xy[0] <= 0.1 + SOLVER_TOLERANCE_M


def test_mirrored_lateral_push_mirrors_the_plan():
    """Mirror y -> -y (and left <-> right): the plan mirrors, to solver tolerance."""
    left_first = WalkingMpc(gait=GaitConfig(first_stance_side="left"))
    right_first = WalkingMpc(gait=GaitConfig(first_stance_side="right"))
    mirror = np.array([1.0, -1.0])
    rng = np.random.default_rng(2018)
    for _ in range(5):
        time_s = float(rng.integers(10, 40)) * 0.1
        state = rng.normal(scale=[[0.02, 0.03], [0.1, 0.2], [0.1, 0.3]])
        left = np.array([0.0, 0.1]) + rng.normal(scale=0.01, size=2)
        right = np.array([0.0, -0.1]) + rng.normal(scale=0.01, size=2)
        plan = left_first.solve(time_s, state, Footholds(left, right), 4)
        twin = right_first.solve(time_s, state * mirror, Footholds(right * mirror,
                                                                   left * mirror), 4)
        assert not plan.failed and not twin.failed
        np.testing.assert_allclose(twin.zmp, plan.zmp * mirror, atol=SOLVER_TOLERANCE_M)
        np.testing.assert_allclose(twin.slack, plan.slack * mirror, atol=SOLVER_TOLERANCE_M)
        np.testing.assert_allclose(twin.com_position[:, :2], plan.com_position[:, :2] * mirror,
                                   atol=SOLVER_TOLERANCE_M)
        assert [s.side for s in twin.footsteps] == [
            "right" if s.side == "left" else "left" for s in plan.footsteps]
        for a, b in zip(twin.footsteps, plan.footsteps, strict=True):
            np.testing.assert_allclose(a.position_xy, b.position_xy * mirror,
                                       atol=SOLVER_TOLERANCE_M)


# ---------------------------------------------------------------- fallback
def test_failed_solve_returns_the_previous_plan_shifted():
    good = WalkingMpc()
    # One daqp iteration cannot solve this QP: a real solver failure (exitflag -4).
    starved = WalkingMpc(mpc=MpcConfig(max_solver_iterations=1))
    footholds = good.initial_footholds()
    state = np.array([[0.0, 0.01], [0.0, 0.05], [0.0, 0.0]])
    previous = good.solve(1.2, state, footholds, 4)
    assert not previous.failed
    fallback = starved.solve(1.3, previous.com_state_at(1.3)[:, :2], footholds, 4,
                             previous_plan=previous)
    assert fallback.failed and "daqp exitflag" in fallback.status
    assert fallback.start_time_s == pytest.approx(1.3)
    # Shifted: the same trajectory wherever the two horizons overlap.
    for t in np.linspace(1.3, previous.sample_times_s[-1], 23):
        np.testing.assert_allclose(fallback.com_state_at(t), previous.com_state_at(t),
                                   atol=1e-12)
    np.testing.assert_allclose(fallback.zmp[:-1], previous.zmp[1:], atol=0)
    np.testing.assert_allclose(fallback.slack[:-1], previous.slack[1:], atol=0)
    assert all(np.all(np.isfinite(getattr(fallback, name))) for name in
               ("com_position", "com_velocity", "com_acceleration", "zmp", "slack"))
    # With no previous plan: the standing plan, finite, also flagged.
    standing = starved.solve(1.3, state, footholds, 4)
    assert standing.failed and np.all(np.isfinite(standing.com_position))
    assert np.all(standing.com_jerk_xy == 0.0)


def test_gait_clock():
    mpc = WalkingMpc()
    # Initial double support 1.0 s, then cycles of 0.1 s double + 1.0 s single.
    state = mpc.gait_state(0.5)
    assert state["in_double_support"] and state["stance_side"] == "left"
    assert state["touchdown_time_s"] == pytest.approx(2.0)
    state = mpc.gait_state(2.05)
    assert state["in_double_support"] and state["stance_side"] == "right"
    assert state["gait_phase"] == pytest.approx(0.05 / 1.1)
    state = mpc.gait_state(2.6)
    assert not state["in_double_support"]
    assert state["liftoff_time_s"] == pytest.approx(2.1)
    assert state["touchdown_time_s"] == pytest.approx(3.1)
    assert 0.0 <= mpc.gait_state(3.0999999)["gait_phase"] < 1.0
    assert math.isclose(mpc.gait_state(3.1)["gait_phase"], 0.0, abs_tol=1e-9)


def test_fast_gait_clock_is_gait_state():
    # The footstep port's per-tick clock against the validated dict version, on every
    # 1 kHz tick of 8 s and on the phase boundaries (where rounding matters).
    mpc = WalkingMpc()
    times = np.r_[np.arange(8000) * 1e-3, 1.0, 1.1, 2.0, 2.1, 3.1, 3.2, 4.2]
    for t in times:
        state = mpc.gait_state(float(t))
        expected = (state["cycle"], state["in_double_support"], state["gait_phase"])
        assert mpc.gait_clock(float(t)) == expected, t


def test_plan_com_state_between_samples_is_the_exact_jerk_integral(mpc):
    """com_state_at (the 1 kHz reference) against lipm.discrete_lipm over a partial step,
    on every segment of the horizon, before the start and after the horizon."""
    rng = np.random.default_rng(4)
    state = np.array([[0.01, -0.02], [0.1, 0.05], [0.0, 0.3]])
    plan = mpc.solve(0.0, state, mpc.initial_footholds(), 0)
    assert not plan.failed
    T, N = plan.period_s, plan.horizon_steps
    knots = np.concatenate([state[None], np.stack(
        [plan.com_position[:, :2], plan.com_velocity[:, :2], plan.com_acceleration[:, :2]],
        axis=1)])  # (N + 1, 3, 2): the state at the start of each jerk segment
    jerks = np.vstack([plan.com_jerk_xy, np.zeros((1, 2))])  # zero after the horizon
    for k in range(N + 1):
        tau = float(rng.uniform(0.0, T))
        A, B = discrete_lipm(tau)
        expected = A @ knots[k] + np.outer(B, jerks[k])
        got = plan.com_state_at(plan.start_time_s + k * T + tau)
        # 1e-12: float rounding of two evaluations of the same cubic.
        np.testing.assert_allclose(got[:, :2], expected, atol=1e-12)
        np.testing.assert_array_equal(got[:, 2], plan.initial_com_state[:, 2])
        # The flat form the 1 kHz port writes, against the same independent integral.
        flat = np.array(plan.com_state_flat(plan.start_time_s + k * T + tau)).reshape(3, 3)
        np.testing.assert_allclose(flat[:, :2], expected, atol=1e-12)
    np.testing.assert_array_equal(plan.com_state_at(plan.start_time_s - 0.5),
                                  plan.initial_com_state)


@pytest.mark.parametrize("terminal, path_weight", [(True, 0.0), (False, 0.0), (True, 300.0)],
                         ids=["terminal", "no_terminal", "terminal_lateral_path"])
def test_plan_matches_an_independent_symbolic_formulation(terminal, path_weight):
    """The MPC written out from the problem statement, solved by Clarabel, vs the plan.

    Independent of the per-phase matrices: dynamics by repeated A x + B u, the
    support foot of each sample from the touchdown times by hand, every
    constraint and cost term spelled out symbolically; with ``terminal`` the
    capture point at the horizon end held by a virtual footstep, one slack from
    N_D on and the CoM kept off a body half-plane (planned margin inside it); with
    ``path_weight`` each footstep pulled to its place beside a walking path that starts
    at the initial stance's mid point (y = 0.05 m) and moves with the lateral command.
    """
    from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

    wall = NoStepHalfPlane((-1.0, 0.0), -0.12)  # footsteps at x <= 0.12 m
    body = NoStepHalfPlane((0.0, -2.0), -0.5)  # CoM at y <= 0.25 m (scaled normal)
    cfg = MpcConfig(terminal="capture" if terminal else "none",
                    lateral_path_weight=path_weight)
    gait = GaitConfig()
    start = Footholds(np.array([0.0, 0.05 + 0.5 * gait.nominal_step_width_m]),
                      np.array([0.0, 0.05 - 0.5 * gait.nominal_step_width_m]))
    mpc = WalkingMpc(mpc=cfg, no_step_half_planes=[wall], body_half_planes=[body],
                     initial_footholds=start)
    t0, delay = 2.7, 3
    if path_weight:
        # A state needing no slack, so the path term (not a width limit) places the feet.
        v_ref = np.array([0.1, 0.02])
        state = np.array([[-0.1, 0.02], [0.1, 0.05], [0.0, 0.0]])
        right, left = np.array([-0.1, 0.0]), np.array([-0.1, 0.2])
    else:
        v_ref = np.array([0.1, 0.0])
        state = np.array([[0.01, -0.03], [0.5, 0.12], [0.2, -0.1]])
        right, left = np.array([0.0, -0.09]), np.array([0.0, 0.1])  # stance: right (landed 2.0)
    plan = mpc.solve(t0, state, Footholds(left, right), delay, v_ref)
    assert not plan.failed
    if path_weight:
        without = WalkingMpc(mpc=dataclasses.replace(cfg, lateral_path_weight=0.0),
                             no_step_half_planes=[wall], body_half_planes=[body],
                             initial_footholds=start).solve(
            t0, state, Footholds(left, right), delay, v_ref)
        # The term moves the right foot 2.3 cm toward its place at y = -0.016 m.
        assert plan.footsteps[1].position_xy[1] - without.footsteps[1].position_xy[1] \
            == pytest.approx(0.023, abs=0.002)

    T, N, h = 0.1, 16, 0.78
    A, B = discrete_lipm(T)
    half = 0.5 * 0.1 * np.array([0.22, 0.12])
    prog = MathematicalProgram()
    U = prog.NewContinuousVariables(N, 2, "U")
    F = prog.NewContinuousVariables(2, 2, "F")  # footstep 2 (left, lands 3.1), 3 (right, 4.2)
    S = prog.NewContinuousVariables(N, 2, "S")
    V = prog.NewContinuousVariables(2, "V")  # the virtual footstep (left) after 4.3 s
    omega = math.sqrt(GRAVITY / h)
    cost = 0
    for axis in range(2):
        x = [float(value) for value in state[:, axis]]
        for k in range(N):
            # Scalar loops: numpy's object matmul warns on symbolic entries.
            x = [sum(A[i, j] * x[j] for j in range(3)) + B[i] * U[k, axis] for i in range(3)]
            sample_time = t0 + (k + 1) * T
            # Single support on a foot from 0.1 s after its touchdown; the double
            # support sample keeps the previous stance foot.
            if sample_time < 3.2 - 1e-9:
                center = right[axis]
            elif sample_time < 4.3 - 1e-9:
                center = F[0, axis]
            else:
                center = F[1, axis]
            zmp = x[0] - h / GRAVITY * x[2]
            prog.AddLinearConstraint(zmp + S[k, axis] - center >= -half[axis])
            prog.AddLinearConstraint(zmp + S[k, axis] - center <= half[axis])
            cost += cfg.jerk_weight * U[k, axis] ** 2
            cost += cfg.velocity_weight * (x[1] - v_ref[axis]) ** 2
            cost += cfg.zmp_weight * (zmp - center) ** 2
            cost += cfg.slack_weight * S[k, axis] ** 2
            if k < delay:
                prog.AddLinearConstraint(S[k, axis] == 0.0)
            else:
                prog.AddBoundingBoxConstraint(-0.5, 0.5, S[k, axis])
            if terminal and k > delay:
                prog.AddLinearConstraint(S[k, axis] == S[delay, axis])
            if terminal and axis == 1:
                prog.AddLinearConstraint(x[0] <= 0.25 - cfg.body_keep_out_margin_m)
        if terminal:
            # Capture point at 4.3 s (after footstep 3, the right foot F[1], landed
            # at 4.2 s) inside the virtual left footstep's box shifted by S_N.
            capture = x[0] + x[1] / omega
            prog.AddLinearConstraint(capture + S[N - 1, axis] - V[axis] >= -half[axis])
            prog.AddLinearConstraint(capture + S[N - 1, axis] - V[axis] <= half[axis])
            cost += VIRTUAL_FOOTSTEP_WEIGHT * (V[axis] - F[1, axis]) ** 2
    previous = [right, F[0], F[1]]
    width = [+1.0, -1.0]  # left lands left of right, then right of left
    for j in range(2):
        dx = F[j, 0] - previous[j][0]
        dy = F[j, 1] - previous[j][1]
        prog.AddLinearConstraint(dx <= gait.max_step_length_m)
        prog.AddLinearConstraint(dx >= -gait.max_step_length_m)
        prog.AddLinearConstraint(width[j] * dy >= gait.min_step_width_m)
        prog.AddLinearConstraint(width[j] * dy <= gait.max_step_width_m)
        prog.AddLinearConstraint(-F[j, 0] >= -0.12)
        cost += cfg.footstep_regularization_weight * (dx - v_ref[0] * 1.1) ** 2
        cost += cfg.footstep_regularization_weight * (
            dy - v_ref[1] * 1.1 - width[j] * gait.nominal_step_width_m) ** 2
        # Its place beside the path: y = 0.05 m + v_y * touchdown (3.1 s, 4.2 s).
        place = 0.05 + v_ref[1] * (3.1, 4.2)[j] + width[j] * 0.5 * gait.nominal_step_width_m
        cost += path_weight * (F[j, 1] - place) ** 2
    if terminal:
        # V relative to F[1]: |dx| <= 0.3, the left foot 0 .. 0.4 m to the left
        # (width 0: staying on F[1] counts), and the wall.
        prog.AddLinearConstraint(V[0] - F[1, 0] <= gait.max_step_length_m)
        prog.AddLinearConstraint(V[0] - F[1, 0] >= -gait.max_step_length_m)
        prog.AddLinearConstraint(V[1] - F[1, 1] >= 0.0)
        prog.AddLinearConstraint(V[1] - F[1, 1] <= gait.max_step_width_m)
        prog.AddLinearConstraint(-V[0] >= -0.12)
    else:
        cost += V[0] ** 2 + V[1] ** 2  # V unused: pinned to 0, the rest unchanged
    prog.AddQuadraticCost(0.5 * cost, is_convex=True)
    # The objective is ~5e5 (the slack weight 1e6 times the slack needed), so
    # Clarabel's default relative gap 1e-8 leaves ~5e-3 of cost: enough to move
    # weakly weighted variables (the virtual footstep) by 5e-5 m. Tight tolerances.
    options = SolverOptions()
    for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
        options.SetOption(ClarabelSolver().solver_id(), name, 1e-12)
    result = ClarabelSolver().Solve(prog, None, options)
    assert result.is_success()
    steps = result.GetSolution(F)
    # Clarabel's interior point stops near 1e-8 relative; 1e-5 m is far below
    # any physical scale and far above both solvers' errors.
    np.testing.assert_allclose([s.position_xy for s in plan.footsteps], steps, atol=1e-5)
    np.testing.assert_allclose(plan.com_jerk_xy, result.GetSolution(U), atol=1e-3)
    np.testing.assert_allclose(plan.slack, result.GetSolution(S), atol=1e-5)
    assert [s.side for s in plan.footsteps] == ["left", "right"]
    assert [s.touchdown_time_s for s in plan.footsteps] == pytest.approx([3.1, 4.2])
    if terminal:
        np.testing.assert_allclose(plan.virtual_footstep_xy, result.GetSolution(V), atol=1e-5)
        assert plan.status == "solved"
        if not path_weight:
            assert np.max(plan.com_position[:, 1]) == pytest.approx(0.2, abs=1e-6)  # active
        assert np.ptp(plan.slack[delay:], axis=0) == pytest.approx([0.0, 0.0], abs=1e-9)
    else:
        assert plan.virtual_footstep_xy is None


def test_paper_stage1_builds_no_terminal_rows():
    """``terminal: none`` is the paper's Stage 1: slack, jerk and footsteps only; no
    virtual footstep, no terminal rows, no softened retry."""
    wall = NoStepHalfPlane((0.0, -1.0), -0.30)
    paper = WalkingMpc(mpc=MpcConfig(terminal="none"), no_step_half_planes=[wall])
    capture = WalkingMpc(mpc=MpcConfig(terminal="capture"), no_step_half_planes=[wall])
    N, m = paper.horizon_steps, paper._m
    assert paper.num_variables == 4 * N + 2 * m
    assert capture.num_variables == 4 * N + 2 * m + 2
    for phase in paper._phases:
        # ZMP rows (2 N), kinematic rows (2 m), one half-plane row per footstep (m).
        assert phase.constraint_matrix.shape == (2 * N + 3 * m, 4 * N + 2 * m)
        assert phase.terminal_reference == -1
    for phase in capture._phases:
        # + per axis N - 1 rows S_k - S_{k+1} (one slack from N_D on), the capture
        # row and the V - R row, + V's half-plane row.
        assert phase.constraint_matrix.shape[0] == 2 * N + 3 * m + 2 * (N - 1) + 5
    assert paper._relaxed_backend is None
    state = np.array([[0.0, 0.09], [0.0, 0.15], [0.0, 0.0]])
    plan = paper.solve(1.5, state, Footholds(np.array([0.0, 0.1]), np.array([0.0, -0.1])), 4)
    assert plan.virtual_footstep_xy is None and plan.terminal_capture_point_xy is None


def test_a_negative_lateral_path_weight_is_refused():
    with pytest.raises(ConfigError,
                       match=r"mpc\.lateral_path_weight=-1\.0 must be finite and >= 0"):
        MpcConfig(lateral_path_weight=-1.0).validate()


def test_terminal_mode_is_validated_and_an_unknown_key_is_refused():
    from drake_handmpc.scenarios.scenario import load_scenario

    with pytest.raises(ConfigError, match=r"mpc\.terminal='soft' must be one of"):
        MpcConfig(terminal="soft").validate()
    with pytest.raises(ConfigError, match=r"unknown field mpc\.terminal_capture_constraint "
                                          r"\(not in MpcConfig\)"):
        load_scenario(scenario_text="{mpc: {terminal_capture_constraint: false}}")
    assert load_scenario(scenario_text="{mpc: {terminal: none}}").mpc.terminal == "none"


def test_no_hand_delay_leaves_no_slack_anywhere():
    """N_D = N (no hand): every S_k is exactly 0, even when the push needs a shift."""
    wall = NoStepHalfPlane((0.0, -1.0), -0.30)
    state = np.array([[0.0, 0.09], [0.0, 0.15], [0.0, 0.0]])
    footholds = Footholds(np.array([0.0, 0.1]), np.array([0.0, -0.1]))
    for terminal in ("none", "capture"):
        mpc = WalkingMpc(mpc=MpcConfig(terminal=terminal), no_step_half_planes=[wall])
        plan = mpc.solve(1.5, state, footholds, mpc.horizon_steps)
        assert not plan.failed
        assert np.all(plan.slack == 0.0)
        with pytest.raises(ConfigError, match="reach_delay_steps=17"):
            mpc.solve(1.5, state, footholds, mpc.horizon_steps + 1)


def _pushed_reduced_model_state(scale):
    """The reduced model 0.1 s after a 110 N push toward the wall (CoM position, velocity
    and acceleration, m, m/s, m/s^2), scaled by ``scale``."""
    return scale * np.array([[0.0, 0.0584], [0.0, -0.0620], [0.0, -0.5987]])


def test_capture_slack_is_the_exact_minimal_shift_at_every_reach_delay():
    """Capture mode: S is one shift from N_D on (zero before) and equals
    minimal_capture_shift (-e / G from the stepping-only plan and the prediction
    matrices) to 1e-6 relative at every N_D = 1..N-1, on pushed states (the push scaled
    down for late reaches so that the shift stays below max_slack_m and the terminal rows
    are not softened). The continuous-time form e / (exp(omega (N - N_D) T) - 1) is off."""
    from drake_handmpc.running.reduced_loop import lipm_push_scenario
    from drake_handmpc.walking import minimal_capture_shift

    wall = lipm_push_scenario().environment()
    mpc = WalkingMpc(no_step_half_planes=wall.no_step_half_planes())
    feet = Footholds(np.array([0.0, 0.1]), np.array([0.0, -0.1]))
    N, T = mpc.horizon_steps, mpc.period_s
    omega = math.sqrt(GRAVITY / mpc.robot.com_height_m)
    continuous_off = []
    for delay in range(1, N):
        for scale in (1.0, 0.8, 0.6, 0.5, 0.4, 0.3):
            state = _pushed_reduced_model_state(scale)
            plan = mpc.solve(1.9, state, feet, delay)
            if plan.status == "solved":
                break
        assert plan.status == "solved", (delay, plan.status)
        shift = minimal_capture_shift(mpc, 1.9, state, feet, delay)
        assert abs(shift[1]) > 0.01 and shift[0] == 0.0  # a real shift, lateral only
        assert np.all(plan.slack[:delay] == 0.0)
        assert np.ptp(plan.slack[delay:, 1]) < 1e-9
        np.testing.assert_allclose(plan.slack[delay], shift, rtol=1e-6, atol=1e-12)
        stepping = mpc.solve(1.9, state, feet, N)
        xi = stepping.terminal_capture_point_xy
        half = mpc.conservative_half_size
        error = xi - np.clip(xi, stepping.virtual_footstep_xy - half,
                             stepping.virtual_footstep_xy + half)
        continuous = -error[1] / np.expm1(omega * (N - delay) * T)
        continuous_off.append(abs(continuous / shift[1] - 1.0))
    # The continuous-time form is 2.5-12.8 % off on these states (it leaves out the 1 of
    # xi_N + S and the jerk model's smaller gain): the test would fail with it.
    assert min(continuous_off) > 0.02 and max(continuous_off) > 0.1, continuous_off


def test_keep_out_rows_only_ever_ask_for_more_than_the_minimal_shift():
    """With the reduced model's CoM keep-out rows the capture mode's S is at least the
    minimal shift (the keep-out is not preserved by the shift map), equal where the rows
    do not bind (early reaches), more where they do."""
    from drake_handmpc.running.reduced_loop import lipm_push_scenario
    from drake_handmpc.walking import minimal_capture_shift

    wall = lipm_push_scenario().environment()
    mpc = WalkingMpc(no_step_half_planes=wall.no_step_half_planes(),
                     body_half_planes=wall.body_half_planes())
    feet = Footholds(np.array([0.0, 0.1]), np.array([0.0, -0.1]))
    state = _pushed_reduced_model_state(1.0)
    ratios = []
    for delay in range(1, 9):
        plan = mpc.solve(1.9, state, feet, delay)
        assert plan.status == "solved"
        shift = minimal_capture_shift(mpc, 1.9, state, feet, delay)
        ratios.append(plan.slack[delay, 1] / shift[1])
    assert all(r >= 1.0 - 1e-9 for r in ratios), ratios
    assert ratios[0] == pytest.approx(1.0, rel=1e-6) and ratios[-1] > 1.05, ratios


def test_body_keep_out_margin_is_validated():
    with pytest.raises(ConfigError, match=r"mpc.body_keep_out_margin_m.*-0.01"):
        MpcConfig(body_keep_out_margin_m=-0.01).validate()
    with pytest.raises(ConfigError, match=r"body_half_planes\[0\]"):
        WalkingMpc(body_half_planes=[(0.0, -1.0)])


def test_out_of_reach_plan_is_the_plan_on_that_polygon():
    """With ``out_of_reach_polygon_scale`` 0.9 a plan made while the hand is out of reach
    is, to 1e-9 m, the plan of an MPC configured with ``support_polygon_scale`` 0.9 (an
    independent build of the same QP on the other box), and differs from the conservative
    plan; with the option off the flag changes nothing (bit for bit). The pushed state
    needs the real foot's room: on the 0.1 box the plan is different."""
    wall = NoStepHalfPlane((0.0, -1.0), -0.30)
    state = np.array([[0.0, 0.05], [0.0, 0.25], [0.0, 0.0]])
    footholds = Footholds(np.array([0.0, 0.1]), np.array([0.0, -0.1]))
    option = WalkingMpc(mpc=MpcConfig(out_of_reach_polygon_scale=0.9),
                        no_step_half_planes=[wall])
    real = WalkingMpc(mpc=MpcConfig(support_polygon_scale=0.9), no_step_half_planes=[wall])
    off = WalkingMpc(no_step_half_planes=[wall])
    N = option.horizon_steps
    planned = option.solve(1.5, state, footholds, N, hand_out_of_reach=True)
    expected = real.solve(1.5, state, footholds, N)
    conservative = option.solve(1.5, state, footholds, N)
    assert not planned.failed and not expected.failed
    assert planned.out_of_reach_polygon and not conservative.out_of_reach_polygon
    for name in ("com_position", "zmp", "zmp_lower", "zmp_upper", "slack"):
        np.testing.assert_allclose(getattr(planned, name), getattr(expected, name), atol=1e-9)
    np.testing.assert_allclose(planned.footsteps[0].position_xy,
                               expected.footsteps[0].position_xy, atol=1e-9)
    assert np.max(np.abs(planned.zmp - conservative.zmp)) > 1e-3
    assert np.allclose(conservative.zmp_upper - conservative.zmp_lower,
                       0.1 / 0.9 * (planned.zmp_upper - planned.zmp_lower))
    flagged = off.solve(1.5, state, footholds, N, hand_out_of_reach=True)
    unflagged = off.solve(1.5, state, footholds, N)
    assert not flagged.out_of_reach_polygon
    for name in ("com_position", "zmp", "zmp_lower", "zmp_upper", "slack"):
        assert np.array_equal(getattr(flagged, name), getattr(unflagged, name))


@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan")])
def test_out_of_reach_polygon_scale_is_validated(value):
    with pytest.raises(ConfigError, match="mpc.out_of_reach_polygon_scale"):
        MpcConfig(out_of_reach_polygon_scale=value).validate()
