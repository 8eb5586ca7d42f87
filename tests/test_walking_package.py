"""The walking package's seams: the one gait clock, the planner interface, a second planner."""

from __future__ import annotations

import numpy as np
import pytest

from drake_handmpc.core.config import GaitConfig, MpcConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import prediction_matrices
from drake_handmpc.walking.gait import GaitSchedule, stride_duration_s, stride_phase_time_s
from drake_handmpc.walking.lipm_mpc import WalkingMpc
from drake_handmpc.walking.plan import ComSegments, Footholds
from drake_handmpc.walking.planner import WalkingPlanner, make_walking_planner
from drake_handmpc.walking.support_hold import SupportHoldConfig, SupportHoldPlanner


@pytest.mark.parametrize("gait", [
    GaitConfig(),
    GaitConfig(single_support_s=0.8, double_support_s=0.2, initial_double_support_s=0.6),
])
def test_stride_phases_land_on_the_schedules_liftoffs(gait):
    # The push experiments' stride phase (seconds arithmetic from the config) and the
    # MPC's schedule (whole ticks) are one clock: counted from the first stance foot's
    # other foot, phase 0 is footstep 1's liftoff, phase 0.5 footstep 2's, and a full
    # stride later footstep 3's; counted from the first stance foot, phase 0 is
    # footstep 2's liftoff.
    schedule = GaitSchedule.from_config(gait, MpcConfig())
    first_swing = schedule.side_of_footstep(1)
    first_stance = schedule.side_of_footstep(2)
    assert stride_phase_time_s(0.0, first_swing, gait) == pytest.approx(
        schedule.footstep_times(1)[0], abs=1e-12)
    assert stride_phase_time_s(0.5, first_swing, gait) == pytest.approx(
        schedule.footstep_times(2)[0], abs=1e-12)
    assert stride_phase_time_s(0.0, first_swing, gait) + stride_duration_s(gait) == \
        pytest.approx(schedule.footstep_times(3)[0], abs=1e-12)
    assert stride_phase_time_s(0.0, first_stance, gait) == pytest.approx(
        schedule.footstep_times(2)[0], abs=1e-12)
    # At phase 0.25 the named foot swings, whichever it is.
    for side in (first_swing, first_stance):
        state = schedule.state(stride_phase_time_s(0.25, side, gait))
        assert not state["in_double_support"]
        assert state["swing_side"] == side


def test_both_planners_declare_the_interface_and_the_config_picks_one():
    assert isinstance(make_walking_planner(MpcConfig()), WalkingMpc)
    assert isinstance(make_walking_planner(SupportHoldConfig()), SupportHoldPlanner)
    for planner in (WalkingMpc(), SupportHoldPlanner()):
        assert isinstance(planner, WalkingPlanner)
    with pytest.raises(ConfigError, match="mpc=.*no walking planner"):
        make_walking_planner(GaitConfig())


def test_com_segments_reproduce_the_plans_samples():
    # ComSegments integrates the held jerk from the initial state; the plan's samples
    # come from the prediction matrices. The two must agree at every sample time.
    mpc = WalkingMpc()
    state = np.array([[0.01, -0.02], [0.1, 0.05], [0.0, 0.0]])
    plan = mpc.solve(1.3, state, mpc.initial_footholds(), 0, (0.2, 0.0))
    segments = ComSegments.of_plan(plan)
    for k, t in enumerate(plan.sample_times_s):
        flat = np.array(segments.state_flat(t)).reshape(3, 3)
        np.testing.assert_allclose(flat[0], plan.com_position[k], atol=1e-12)
        np.testing.assert_allclose(flat[1], plan.com_velocity[k], atol=1e-12)
        np.testing.assert_allclose(flat[2, :2], plan.com_acceleration[k, :2], atol=1e-12)


def test_support_hold_solve_is_the_least_squares_optimum():
    # Brute force: stack the weighted residuals of the cost and solve them by lstsq.
    config = SupportHoldConfig()
    planner = SupportHoldPlanner(config=config)
    footholds = Footholds(np.array([0.02, 0.1]), np.array([-0.01, -0.1]))
    state = np.array([[0.0, 0.03], [0.05, -0.1], [0.2, 0.1]])
    time_s = 1.4  # single support on the left foot (first swing: right)
    plan = planner.solve(time_s, state, footholds, 0)
    pred = prediction_matrices(config.period_s, config.horizon_steps, 0.78)
    N = config.horizon_steps
    # Reference by hand for the default gait: the left foot stands 1.0-2.0 s (the right
    # swings), the sample at 2.0 s is cycle 1's double support (still the left foot, the
    # one about to lift off), from 2.1 s the right foot stands.
    times = time_s + config.period_s * (1 + np.arange(N))
    reference = np.where((times < 2.05)[:, None], footholds.left_xy, footholds.right_xy)
    for axis in range(2):
        x0 = state[:, axis]
        rows = np.vstack([np.sqrt(config.jerk_weight) * np.eye(N),
                          np.sqrt(config.zmp_weight) * pred.zmp_jerk,
                          np.sqrt(config.velocity_weight) * pred.velocity_jerk])
        rhs = np.concatenate([np.zeros(N),
                              np.sqrt(config.zmp_weight)
                              * (reference[:, axis] - pred.zmp_state @ x0),
                              -np.sqrt(config.velocity_weight) * pred.velocity_state @ x0])
        expected = np.linalg.lstsq(rows, rhs, rcond=None)[0]
        np.testing.assert_allclose(plan.com_jerk_xy[:, axis], expected, rtol=1e-7, atol=1e-9)
    assert all(np.array_equal(step.position_xy, footholds.of(step.side))
               for step in plan.footsteps)


def test_second_planner_walks_in_place_on_the_reduced_plant():
    # One new module plus one table entry: the reduced closed loop's own builder takes
    # SupportHoldConfig as its `mpc` and runs the planner through WalkingMpcSystem.
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from drake_handmpc.running.reduced_loop import add_lipm_walk

    duration = 3.4  # initial double support 1.0 s, then two 1.1 s cycles and a bit
    builder = DiagramBuilder()
    from drake_handmpc.experiments.lipm_walk import lipm_walk_scenario

    handles = add_lipm_walk(builder, lipm_walk_scenario(duration, mpc=SupportHoldConfig(),
                                                           reach_delay_steps=0))
    assert isinstance(handles.walking_mpc.planner, SupportHoldPlanner)
    station = handles.station.diagram  # the plant is inside: its ports by name
    com_log = LogVectorOutput(station.GetOutputPort("com_state"), builder, 0.01)
    feet_log = LogVectorOutput(station.GetOutputPort("foot_state"), builder, 0.01)
    fallen_log = LogVectorOutput(station.GetOutputPort("fallen"), builder, 0.01)
    simulator = Simulator(builder.Build())
    simulator.get_mutable_integrator().set_maximum_step_size(0.01)
    simulator.AdvanceTo(duration)
    root = simulator.get_context()
    com = com_log.FindLog(root).data().T
    feet = feet_log.FindLog(root).data().T
    times = com_log.FindLog(root).sample_times()
    assert fallen_log.FindLog(root).data().max() < 0.5
    mpc_context = handles.walking_mpc.GetMyContextFromRoot(root)
    assert handles.walking_mpc.failure_count(mpc_context) == 0
    # The gait ran: each foot was in the air at some sample, and it landed in place.
    assert feet[:, 4].min() < 0.5 and feet[:, 5].min() < 0.5
    np.testing.assert_allclose(feet[-1, :4], [0.0, 0.1, 0.0, -0.1], atol=1e-12)
    # The CoM went over each stance foot: toward +y while the right foot swings
    # (1.0-2.0 s), toward -y while the left one does (2.1-3.1 s). A planner that
    # ignored the support would leave it at y = 0 (and the LIPM would fall).
    first = (times > 1.4) & (times < 1.9)
    second = (times > 2.5) & (times < 3.0)
    assert com[first, 1].max() > 0.03
    assert com[second, 1].min() < -0.03
