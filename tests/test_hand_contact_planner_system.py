"""HandContactPlannerSystem: Algorithm 1's mode machine, stepped by hand with fixed inputs."""

from dataclasses import replace

import numpy as np
import pytest

from drake_handmpc import ConfigError
from drake_handmpc.contact_force import solve_contact_force
from drake_handmpc.contact_planner import ContactPlannerConfig, plan_contact
from drake_handmpc.contacts import ContactCandidate, rotation_from_normal
from drake_handmpc.lipm import delta_zmp
from drake_handmpc.systems.hand_contact_planner_system import (
    HandContactPlannerSystem,
    HandMode,
)
from drake_handmpc.walking_mpc import WalkingMpc

MASS = 62.5  # kg
WALL_Y = 0.9  # m, a wall on the robot's left, its face the plane y = 0.9


def _candidates():
    normal = (0.0, -1.0, 0.0)  # out of the wall, toward the robot
    rotation = rotation_from_normal(normal)
    return [
        ContactCandidate((0.0, WALL_Y, 1.0), rotation, 1.0, 300.0, "near"),
        ContactCandidate((0.3, WALL_Y, 1.1), rotation, 1.0, 300.0, "ahead"),
        ContactCandidate((0.0, WALL_Y, 3.0), rotation, 1.0, 300.0, "too_high"),
    ]


def _plan_with_slack(slack_y, start_step=4):
    """A standing plan whose slack asks for a ZMP shift toward -y from ``start_step`` on."""
    mpc = WalkingMpc()
    footholds = mpc.initial_footholds()
    plan = mpc.standing_plan(0.0, np.zeros((3, 2)), footholds)
    slack = np.zeros_like(plan.slack)
    slack[start_step:, 1] = slack_y
    return replace(plan, slack=slack, failed=False, status="solved")


def _system(**kwargs):
    return HandContactPlannerSystem(
        _candidates(), ContactPlannerConfig(), mpc_period_s=0.1, horizon_steps=16,
        period_s=0.01, **kwargs)


def _fix_inputs(system, context, plan, hand, contact, shoulder=(0.0, 0.25, 1.25)):
    system.get_walking_plan_input_port().FixValue(context, plan)
    system.get_com_state_input_port().FixValue(context, np.array([0, 0, 0.78, 0, 0, 0.0]))
    system.get_hand_position_input_port().FixValue(context, np.asarray(hand, dtype=float))
    system.get_shoulder_position_input_port().FixValue(context, np.asarray(shoulder, dtype=float))
    system.get_hand_contact_input_port().FixValue(context, np.array([float(contact)]))


def _tick(system, context, time_s):
    context.SetTime(time_s)
    system.ExecuteForcedEvents(context, publish=False)
    return system.planner_state(context)


def test_modes_follow_algorithm_1():
    system = _system()
    context = system.CreateDefaultContext()
    quiet = _plan_with_slack(0.0)
    _fix_inputs(system, context, quiet, hand=(0.0, 0.3, 0.75), contact=False)
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.IDLE and s.chosen_index == -1
    # Two candidates are reachable (0.75 m arm): N_D is the quicker one's reach time in steps.
    hand = np.array([0.0, 0.3, 0.75])
    distance = np.linalg.norm(np.array([0.0, WALL_Y, 1.0]) - hand)
    config = ContactPlannerConfig()
    expected_steps = int(np.ceil((distance / config.hand_speed + config.reach_delay) / 0.1 - 1e-9))
    assert s.reach_delay_steps == expected_steps
    assert np.all(s.hand_force_desired == 0.0)

    # Slack appears: the MIQP runs and picks what plan_contact picks.
    pushed = _plan_with_slack(-0.03, start_step=expected_steps)
    _fix_inputs(system, context, pushed, hand=hand, contact=False)
    s = _tick(system, context, 0.01)
    assert s.mode == HandMode.REACHING
    assert s.miqp_solves == 1
    positions = np.array([c.position for c in _candidates()])
    steps = np.ceil(
        (np.linalg.norm(positions - hand, axis=1) / config.hand_speed + config.reach_delay) / 0.1
        - 1e-9).astype(int)
    reference = plan_contact(
        _candidates(), pushed.slack, pushed.com_position, pushed.com_acceleration[:, :2],
        mass=MASS, kappa=config.kappa, reachable=np.array([True, True, False]),
        reach_steps=np.minimum(steps, 15),
    )
    assert reference.index is not None
    assert s.chosen_index == reference.index
    np.testing.assert_allclose(s.hand_target, _candidates()[s.chosen_index].position)

    # Contact sensed: every tick solves the single-candidate QP on the measured CoM.
    _fix_inputs(system, context, pushed, hand=s.hand_target, contact=True)
    t = pushed.sample_times_s[expected_steps] - 1e-3  # inside the slack's first sample
    s = _tick(system, context, t)
    assert s.mode == HandMode.IN_CONTACT and s.reach_delay_steps == 0
    candidate = _candidates()[s.chosen_index]
    k = expected_steps
    direct = solve_contact_force(
        candidate, pushed.slack[k:k + 1], np.array([[0, 0, 0.78]]),
        pushed.com_acceleration[k:k + 1, :2], mass=MASS, kappa=config.kappa)
    np.testing.assert_allclose(s.hand_force_desired, direct.forces[0], atol=1e-9)
    # The force shifts the ZMP by the requested slack (eq. 7) and pushes away from the wall.
    shift = delta_zmp(MASS, [0, 0, 0.78], pushed.com_acceleration[k, :2], candidate.position,
                      s.hand_force_desired)
    np.testing.assert_allclose(shift, pushed.slack[k], atol=1e-9)
    assert s.hand_force_desired[1] < 0.0
    assert s.force_solves == 1

    # Slack back to zero: release, then idle after release_time_s.
    _fix_inputs(system, context, quiet, hand=s.hand_target, contact=True)
    s = _tick(system, context, t + 0.01)
    assert s.mode == HandMode.RELEASING and np.all(s.hand_force_desired == 0.0)
    s = _tick(system, context, t + 0.5)
    assert s.mode == HandMode.IDLE and s.chosen_index == -1


def test_no_reachable_candidate_stays_idle():
    system = _system()
    context = system.CreateDefaultContext()
    # The shoulder far from the wall: nothing within reach.
    _fix_inputs(system, context, _plan_with_slack(-0.03), hand=(0, -2, 0.7), contact=False,
                shoulder=(0.0, -2.0, 1.3))
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.IDLE and s.miqp_solves == 0
    assert s.reach_delay_steps == 15  # N - 1: no candidate, the slack stays late


def test_infeasible_request_stays_idle_with_reason():
    system = _system()
    context = system.CreateDefaultContext()
    # A shift toward the wall (+y) needs a pull: no pushing contact can give it.
    _fix_inputs(system, context, _plan_with_slack(+0.03, start_step=3), hand=(0, 0.3, 0.75),
                contact=False)
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.IDLE and s.miqp_solves == 1 and s.last_reason


def test_disabled_planner_is_inert():
    system = _system(enabled=False)
    context = system.CreateDefaultContext()
    _fix_inputs(system, context, _plan_with_slack(-0.03, start_step=3), hand=(0, 0.3, 0.75),
                contact=False)
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.IDLE and s.miqp_solves == 0 and s.reach_delay_steps == 15


def test_bad_construction_raises_config_error():
    with pytest.raises(ConfigError, match="candidates\\[0\\]"):
        HandContactPlannerSystem(["wall"])
    with pytest.raises(ConfigError, match="period_s"):
        HandContactPlannerSystem(_candidates(), period_s=0.0)
    with pytest.raises(ConfigError, match="horizon_steps"):
        HandContactPlannerSystem(_candidates(), horizon_steps=1)
    with pytest.raises(ConfigError, match="arm_length"):
        HandContactPlannerSystem(_candidates(), ContactPlannerConfig(arm_length=float("nan")))


def test_a_non_finite_plan_never_crashes_the_planner():
    # A plan with a NaN CoM acceleration (as a broken upstream solve could give): the
    # MIQP and the contact QP refuse it with ConfigError, and the system records it
    # instead of raising.
    system = _system()
    context = system.CreateDefaultContext()
    good = _plan_with_slack(-0.03, start_step=8)  # 8 steps: the near candidate's reach time
    broken = replace(good, com_acceleration=np.full_like(good.com_acceleration, np.nan))
    _fix_inputs(system, context, broken, hand=(0, 0.3, 0.75), contact=False)
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.IDLE and s.last_status == "invalid_plan"
    assert np.all(np.isfinite(s.hand_force_desired))
    # In contact with a good plan first, then the broken one: zero force, counted.
    _fix_inputs(system, context, good, hand=(0, 0.3, 0.75), contact=False)
    s = _tick(system, context, 0.01)
    assert s.mode == HandMode.REACHING
    _fix_inputs(system, context, broken, hand=s.hand_target, contact=True)
    s = _tick(system, context, 0.02)
    assert s.mode == HandMode.IN_CONTACT and s.last_status == "invalid_plan"
    assert np.all(s.hand_force_desired == 0.0) and s.force_infeasible == 1
