"""HandContactPlannerSystem: Algorithm 1's mode machine, stepped by hand with fixed inputs."""

from dataclasses import replace

import newton_euler  # tests/newton_euler.py
import numpy as np
import pytest
from pydrake.common.value import AbstractValue

from drake_handmpc import ConfigError
from drake_handmpc.contact_planner import ContactPlannerConfig
from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal
from drake_handmpc.hand.command import HandCommand
from drake_handmpc.hand.command_vectors import HandCommandVectors
from drake_handmpc.hand.planner_system import HandContactPlannerSystem, HandMode
from drake_handmpc.walking.lipm_mpc import WalkingMpc

MASS = 62.5  # kg
WALL_Y = 0.9  # m, a wall on the robot's left, its face the plane y = 0.9


CAP = 0.95 * MASS * 9.81  # N, the largest upward hand force (the feet keep 5 %)
SHOULDER = (0.0, 0.25, 1.25)  # m, _fix_inputs' default shoulder
REACH = {"hand_speed": 1.0, "reach_delay": 0.1}
"""The reach-time model these tests were written with (slower than the shipped one), so
the far-ahead candidate's 9 reach steps rule it out of a plan whose slack starts at 8."""


def _brute_force_choice(plan, hand, shoulder=SHOULDER):
    """Total QP1 force cost (N^2) per candidate by search, inf where it cannot do the plan.

    Written from the planner's stated rules, not its code: a candidate further than
    arm_length from the shoulder is out; it reaches in N_D = ceil((|p - hand| / speed +
    delay) / T) steps and cannot push before, so any slack before N_D rules it out; from
    N_D on each step costs the cheapest pyramid force whose Newton-Euler ZMP shift is the
    slack (newton_euler.brute_force_qp1)."""
    config = ContactPlannerConfig(**REACH)
    costs = []
    for candidate in _candidates():
        if np.linalg.norm(candidate.position - np.asarray(shoulder)) > config.arm_length:
            costs.append(np.inf)
            continue
        reach_s = np.linalg.norm(candidate.position - np.asarray(hand)) / config.hand_speed
        steps = min(int(np.ceil((reach_s + config.reach_delay) / 0.1 - 1e-9)), 15)
        if np.any(plan.slack[:steps] != 0.0):
            costs.append(np.inf)
            continue
        total = 0.0
        for k in range(steps, plan.slack.shape[0]):
            cost, _ = newton_euler.brute_force_qp1(
                MASS, plan.com_position[k], plan.com_acceleration[k, :2], candidate.position,
                plan.slack[k], candidate.rotation, candidate.mu, candidate.max_normal_force,
                config.kappa, CAP)
            total += cost
        costs.append(total)
    return np.array(costs)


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
        _candidates(), ContactPlannerConfig(**REACH), mpc_period_s=0.1, horizon_steps=16,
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
    config = ContactPlannerConfig(**REACH)
    expected_steps = int(np.ceil((distance / config.hand_speed + config.reach_delay) / 0.1 - 1e-9))
    assert s.reach_delay_steps == expected_steps
    assert np.all(s.hand_force_desired == 0.0)

    # Slack appears: the MIQP runs and picks what a brute-force search written here picks.
    pushed = _plan_with_slack(-0.08, start_step=expected_steps)
    _fix_inputs(system, context, pushed, hand=hand, contact=False)
    s = _tick(system, context, 0.01)
    assert s.mode == HandMode.REACHING
    assert s.miqp_solves == 1
    costs = _brute_force_choice(pushed, hand)
    # The far-ahead one needs 9 steps (0.757 m at 1 m/s + 0.1 s) but the slack starts at
    # step 8; the high one is out of the arm's reach: only "near" can do it.
    assert np.isfinite(costs[0]) and np.all(np.isinf(costs[1:]))
    assert s.chosen_index == int(np.argmin(costs))
    np.testing.assert_allclose(s.hand_target, _candidates()[s.chosen_index].position)

    # Contact sensed: every tick solves the single-candidate QP on the measured CoM.
    _fix_inputs(system, context, pushed, hand=s.hand_target, contact=True)
    t = pushed.sample_times_s[expected_steps] - 1e-3  # inside the slack's first sample
    s = _tick(system, context, t)
    assert s.mode == HandMode.IN_CONTACT and s.reach_delay_steps == 0
    candidate = _candidates()[s.chosen_index]
    k = expected_steps
    _, searched = newton_euler.brute_force_qp1(
        MASS, (0.0, 0.0, 0.78), pushed.com_acceleration[k, :2], candidate.position,
        pushed.slack[k], candidate.rotation, candidate.mu, candidate.max_normal_force,
        config.kappa, CAP)
    # The search ends within ~1e-6 N of the optimum in f_z (the line's slope is < 1).
    np.testing.assert_allclose(s.hand_force_desired, searched, atol=1e-4)
    # The force shifts the ZMP by the requested slack (moment balance about the ground)
    # and pushes away from the wall.
    shift = newton_euler.zmp_shift(MASS, [0, 0, 0.78], pushed.com_acceleration[k, :2],
                                   candidate.position, s.hand_force_desired)
    np.testing.assert_allclose(shift, pushed.slack[k], atol=1e-9)
    assert s.hand_force_desired[1] < 0.0
    assert s.force_solves == 1

    # Slack back to zero: release, then idle after release_time_s.
    _fix_inputs(system, context, quiet, hand=s.hand_target, contact=True)
    s = _tick(system, context, t + 0.01)
    assert s.mode == HandMode.RELEASING and np.all(s.hand_force_desired == 0.0)
    s = _tick(system, context, t + 0.5)
    assert s.mode == HandMode.IDLE and s.chosen_index == -1


def test_the_cheaper_of_two_feasible_candidates_is_chosen():
    """Slack from step 9: both wall points can reach in time, so the choice is by force
    cost. The brute-force costs (computed here) differ by more than 1 %, and the system
    takes the cheaper. Fails if the MIQP's cost, its reach-time rule or its argmin is wrong
    (e.g. the first feasible candidate rather than the cheapest)."""
    system = _system()
    context = system.CreateDefaultContext()
    hand = np.array([0.0, 0.3, 0.75])
    pushed = _plan_with_slack(-0.08, start_step=9)
    _fix_inputs(system, context, pushed, hand=hand, contact=False)
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.REACHING and s.miqp_solves == 1
    costs = _brute_force_choice(pushed, hand)
    assert np.all(np.isfinite(costs[:2])) and np.isinf(costs[2])
    assert abs(costs[0] - costs[1]) > 0.01 * min(costs[:2])
    assert s.chosen_index == int(np.argmin(costs))


def test_no_reachable_candidate_stays_idle():
    system = _system()
    context = system.CreateDefaultContext()
    # The shoulder far from the wall: nothing within reach.
    _fix_inputs(system, context, _plan_with_slack(-0.08), hand=(0, -2, 0.7), contact=False,
                shoulder=(0.0, -2.0, 1.3))
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.IDLE and s.miqp_solves == 0
    assert s.reach_delay_steps == 16  # N: no candidate, no hand to provide slack


def _out_of_reach_output(system, context) -> float:
    return float(system.get_hand_out_of_reach_output_port().Eval(context)[0])


def test_out_of_reach_latches_after_the_hold_and_clears_after_as_long_in_reach():
    """``hand_out_of_reach`` with ``out_of_reach_after_s`` 0.05 s: set at once when no
    candidate was ever within reach (the shoulder 2 m from the wall, the arm 0.75 m); kept
    while the hand reaches; cleared only after 0.05 s within reach without a break while
    the hand is idle; set again 0.05 s after the last tick in reach; never while
    disabled."""
    config = ContactPlannerConfig(**REACH, out_of_reach_after_s=0.05)
    system = HandContactPlannerSystem(_candidates(), config, mpc_period_s=0.1,
                                      horizon_steps=16, period_s=0.01)
    context = system.CreateDefaultContext()
    far = dict(hand=(0, -2, 0.7), contact=False, shoulder=(0.0, -2.0, 1.3))
    near = dict(hand=(0.0, 0.3, 0.75), contact=False)
    hand = np.array(near["hand"])
    distance = np.linalg.norm(np.array([0.0, WALL_Y, 1.0]) - hand)
    steps = int(np.ceil((distance / config.hand_speed + config.reach_delay) / 0.1 - 1e-9))
    pushed, quiet = _plan_with_slack(-0.08, start_step=steps), _plan_with_slack(0.0)
    _fix_inputs(system, context, quiet, **far)
    assert _out_of_reach_output(system, context) == 0.0  # before the first tick
    expected = []
    for time_s, plan, where in [(0.0, quiet, far), (0.01, quiet, near), (0.03, quiet, near),
                                (0.06, quiet, near), (0.07, quiet, far), (0.10, quiet, far),
                                (0.11, quiet, far), (0.12, pushed, near), (0.20, pushed, near)]:
        _fix_inputs(system, context, plan, **where)
        s = _tick(system, context, time_s)
        assert _out_of_reach_output(system, context) == float(s.out_of_reach)
        expected.append((s.mode, s.out_of_reach))
    idle, reaching = HandMode.IDLE, HandMode.REACHING
    assert expected == [(idle, True), (idle, True), (idle, True), (idle, False), (idle, False),
                        (idle, False), (idle, True), (reaching, True), (reaching, True)]
    disabled = _system(enabled=False)
    context = disabled.CreateDefaultContext()
    _fix_inputs(disabled, context, quiet, **far)
    s = _tick(disabled, context, 0.0)
    assert not s.out_of_reach and _out_of_reach_output(disabled, context) == 0.0
    with pytest.raises(ConfigError, match="contact_planner.out_of_reach_after_s"):
        ContactPlannerConfig(out_of_reach_after_s=-1.0).validate()


def test_infeasible_request_stays_idle_with_reason():
    system = _system()
    context = system.CreateDefaultContext()
    # A shift toward the wall (+y) needs a pull: no pushing contact can give it.
    _fix_inputs(system, context, _plan_with_slack(+0.08, start_step=3), hand=(0, 0.3, 0.75),
                contact=False)
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.IDLE and s.miqp_solves == 1 and s.last_reason


def test_disabled_planner_is_inert():
    system = _system(enabled=False)
    context = system.CreateDefaultContext()
    _fix_inputs(system, context, _plan_with_slack(-0.08, start_step=3), hand=(0, 0.3, 0.75),
                contact=False)
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.IDLE and s.miqp_solves == 0 and s.reach_delay_steps == 16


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
    good = _plan_with_slack(-0.08, start_step=8)  # 8 steps: the near candidate's reach time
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


def test_the_hand_command_carries_the_chosen_candidate_and_unpacks_into_the_logged_vectors():
    """The ``hand_command`` port holds the candidate object itself (here "near", the only
    one that can reach in time, as the walkthrough above shows by brute force), the
    force the single-candidate QP gives (checked against the brute-force search), and
    HandCommandVectors turns it back into the vectors the logs hold."""
    system = _system()
    context = system.CreateDefaultContext()
    hand = np.array([0.0, 0.3, 0.75])
    _fix_inputs(system, context, _plan_with_slack(0.0), hand=hand, contact=False)
    _tick(system, context, 0.0)
    idle = system.get_hand_command_output_port().Eval(context)
    assert idle.mode == HandMode.IDLE and idle.candidate is None and idle.candidate_index == -1
    np.testing.assert_array_equal(idle.force_desired_W, np.zeros(3))
    np.testing.assert_allclose(idle.target_W, np.array([0.0, 0.25, 1.25]) + [0.0, 0.0, -0.55])

    pushed = _plan_with_slack(-0.08, start_step=8)
    _fix_inputs(system, context, pushed, hand=hand, contact=False)
    _tick(system, context, 0.01)
    near = _candidates()[0].position
    _fix_inputs(system, context, pushed, hand=near, contact=True)
    _tick(system, context, pushed.sample_times_s[8] - 1e-3)
    command = system.get_hand_command_output_port().Eval(context)
    assert isinstance(command, HandCommand)
    assert command.mode == HandMode.IN_CONTACT and command.candidate.name == "near"
    assert command.candidate is system.candidates[0] and command.candidate_index == 0
    np.testing.assert_array_equal(command.target_W, near)
    config = ContactPlannerConfig(**REACH)
    _, searched = newton_euler.brute_force_qp1(
        MASS, (0.0, 0.0, 0.78), pushed.com_acceleration[8, :2], near, pushed.slack[8],
        command.candidate.rotation, 1.0, 300.0, config.kappa, CAP)
    np.testing.assert_allclose(command.force_desired_W, searched, atol=1e-4)

    vectors = HandCommandVectors()
    vectors_context = vectors.CreateDefaultContext()
    vectors.get_hand_command_input_port().FixValue(vectors_context, AbstractValue.Make(command))
    read = {name: vectors.GetOutputPort(name).Eval(vectors_context)
            for name in ("hand_mode", "chosen_contact", "hand_target", "hand_force_desired")}
    assert read["hand_mode"].tolist() == [2.0] and read["chosen_contact"].tolist() == [0.0]
    np.testing.assert_array_equal(read["hand_target"], near)
    np.testing.assert_array_equal(read["hand_force_desired"], command.force_desired_W)
    # An unconnected consumer sees the idle command.
    assert HandCommand.idle().mode == HandMode.IDLE and HandCommand.idle().candidate is None


def test_in_contact_candidate_moves_to_the_palm_foot_and_scales_mu():
    from drake_handmpc.core.contacts import ContactCandidate
    from drake_handmpc.hand.planner_system import _contact_candidate

    candidate = ContactCandidate.from_normal([0.0, -0.65, 0.9], [0.0, 1.0, 0.0], 1.0, 400.0,
                                             "wall")
    palm = np.array([0.01, -0.61, 0.88])  # 4 cm off the plane y = -0.65
    moved = _contact_candidate(candidate, palm, 0.8)
    np.testing.assert_allclose(moved.position, [0.01, -0.65, 0.88], atol=1e-12)
    np.testing.assert_array_equal(moved.rotation, candidate.rotation)
    assert moved.mu == pytest.approx(0.8) and moved.max_normal_force == 400.0
    # A palm far along the surface (a slide of more than 5 cm) keeps the nominal point;
    # no palm and no margin: the candidate itself.
    far = _contact_candidate(candidate, [0.2, -0.61, 0.9], 1.0)
    assert far is candidate
    assert _contact_candidate(candidate, np.full(3, np.nan), 1.0) is candidate
    from drake_handmpc.contact_planner import ContactPlannerConfig

    with pytest.raises(ConfigError, match="contact_friction_margin"):
        HandContactPlannerSystem([candidate], ContactPlannerConfig(contact_friction_margin=1.2))
    with pytest.raises(ConfigError, match="contact_com"):
        HandContactPlannerSystem([candidate], ContactPlannerConfig(contact_com="guess"))


def _reach_plan(slack_x, start_time_s):
    """Slack -0.08 m in y and ``slack_x`` in x from step 9 (both wall points in time),
    as a plan starting at ``start_time_s`` (a new plan: the planner re-solves on it)."""
    plan = _plan_with_slack(-0.08, start_step=9)
    slack = plan.slack.copy()
    slack[9:, 0] = slack_x
    return replace(plan, slack=slack, start_time_s=start_time_s)


@pytest.mark.parametrize("replanning", ["switch", "commit"])
def test_replanning_switches_early_in_the_reach_only_by_its_rule(replanning):
    """Algorithm 1 re-solves the MIQP on every new plan while reaching. The costs come
    from the brute-force search written here: on the first plan "near" is cheaper; on a
    plan 7 % cheaper for "ahead" (inside the 20 % margin) nothing moves; on one 33 %
    cheaper for "ahead" the hand switches while it is far, never once it is within
    switch_lock_distance_m of its target; ``commit`` never switches."""
    hand = np.array([0.0, 0.3, 0.75])
    first, within_margin, cheaper = _reach_plan(0.03, 0.0), _reach_plan(0.0, 0.1), \
        _reach_plan(-0.06, 0.2)
    costs = [_brute_force_choice(p, hand)[:2] for p in (first, within_margin, cheaper)]
    assert costs[0][0] < costs[0][1]  # near first
    assert (1 - 0.2) * costs[1][0] < costs[1][1] < costs[1][0]  # ahead cheaper, by < 20 %
    assert costs[2][1] < (1 - 0.2) * costs[2][0]  # ahead cheaper by > 20 %
    config = ContactPlannerConfig(replanning=replanning)
    for lock in (False, True):
        system = HandContactPlannerSystem(_candidates(), config, mpc_period_s=0.1,
                                          horizon_steps=16, period_s=0.01)
        context = system.CreateDefaultContext()
        _fix_inputs(system, context, first, hand=hand, contact=False)
        s = _tick(system, context, 0.0)
        assert s.mode == HandMode.REACHING and s.chosen_index == 0
        _fix_inputs(system, context, within_margin, hand=hand, contact=False)
        s = _tick(system, context, 0.01)
        assert s.chosen_index == 0 and s.switches == 0
        # The hand on its way (far), or 5 cm from the near target (inside the 10 cm lock).
        where = _candidates()[0].position + np.array([0.0, -0.05, 0.0]) if lock else hand
        _fix_inputs(system, context, cheaper, hand=where, contact=False)
        s = _tick(system, context, 0.02)
        switched = replanning == "switch" and not lock
        assert s.chosen_index == (1 if switched else 0)
        assert s.switches == int(switched)
        assert s.switches_locked == int(replanning == "switch" and lock)
        np.testing.assert_allclose(s.hand_target, _candidates()[s.chosen_index].position)
        assert s.miqp_solves == (3 if replanning == "switch" else 1)
        # The same plan again: no new solve.
        s = _tick(system, context, 0.03)
        assert s.miqp_solves == (3 if replanning == "switch" else 1)


def test_dcm_trigger_shift_is_the_exact_minimal_shift_the_mpc_asks_for():
    """The DCM trigger's Delta Z on a pure-stepping plan after a kick toward a no-step
    limit equals minimal_capture_shift on the same state (1e-9 relative), which is the
    one shift the capture-mode MPC plans with that N_D (1e-6 relative). Fails if the
    gain, the sign or the window is wrong."""
    from drake_handmpc.walking import minimal_capture_shift
    from drake_handmpc.walking.plan import Footholds, NoStepHalfPlane

    wall = NoStepHalfPlane((0.0, -1.0), -0.30)
    mpc = WalkingMpc(no_step_half_planes=[wall])
    state = np.array([[0.0, 0.09], [0.0, 0.25], [0.0, 0.0]])
    feet = Footholds(np.array([0.0, 0.1]), np.array([0.0, -0.1]))
    plan = mpc.solve(1.5, state, feet, mpc.horizon_steps)
    assert np.all(plan.slack == 0.0)
    system = HandContactPlannerSystem(_candidates(), ContactPlannerConfig(trigger="dcm"),
                                      mpc_period_s=0.1, horizon_steps=16, period_s=0.01)
    compared = 0
    for delay in range(1, mpc.horizon_steps):
        delta = system.trigger_shift(plan, delay)
        assert np.all(delta[:delay] == 0.0) and np.all(delta[delay:] == delta[delay])
        exact = minimal_capture_shift(mpc, 1.5, state, feet, delay)
        np.testing.assert_allclose(delta[delay], exact, rtol=1e-9, atol=1e-12)
        assert delta[delay, 1] < 0.0  # toward +y the hand shifts by S < 0
        capture = mpc.solve(1.5, state, feet, delay)
        if capture.status == "solved":
            np.testing.assert_allclose(capture.slack[delay], exact, rtol=1e-6, atol=1e-12)
            compared += 1
    assert compared >= 4  # the early reaches; later ones need more than max_slack_m
    # The slack trigger reads the plan's slack as it is.
    slack_system = _system()
    assert slack_system.trigger_shift(plan, delay) is plan.slack


def test_release_waits_for_the_need_to_stay_gone_for_the_hold_time():
    """release_hold_s = 0.3: a slack that drops below the release threshold and comes back
    within 0.3 s keeps the one contact; one that stays below for 0.3 s releases it."""
    system = _system(release_hold_s=0.3)
    context = system.CreateDefaultContext()
    hand = np.array([0.0, 0.3, 0.75])
    # Slack from step 9: reachable in time (test_the_cheaper_of_two_feasible_candidates...).
    pushed, quiet = _plan_with_slack(-0.08, start_step=9), _plan_with_slack(0.0)
    _fix_inputs(system, context, pushed, hand=hand, contact=False)
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.REACHING
    _fix_inputs(system, context, pushed, hand=s.hand_target, contact=True)
    assert _tick(system, context, 0.05).mode == HandMode.IN_CONTACT
    # The need vanishes at 0.1 s and is back at 0.3 s (0.2 s < the hold): still in contact.
    _fix_inputs(system, context, quiet, hand=s.hand_target, contact=True)
    s = _tick(system, context, 0.1)
    assert s.mode == HandMode.IN_CONTACT and s.release_pending_since_s == pytest.approx(0.1)
    s = _tick(system, context, 0.29)
    assert s.mode == HandMode.IN_CONTACT
    _fix_inputs(system, context, pushed, hand=s.hand_target, contact=True)
    s = _tick(system, context, 0.3)
    assert s.mode == HandMode.IN_CONTACT and s.release_pending_since_s == -1.0
    # Gone from 0.4 s: held until 0.69 s, released at 0.7 s (0.4 + 0.3).
    _fix_inputs(system, context, quiet, hand=s.hand_target, contact=True)
    for t in (0.4, 0.5, 0.69):
        assert _tick(system, context, t).mode == HandMode.IN_CONTACT
    s = _tick(system, context, 0.7)
    assert s.mode == HandMode.RELEASING and np.all(s.hand_force_desired == 0.0)
    assert s.release_pending_since_s == -1.0
    # Without a hold (the default) the same quiet plan releases on its first tick.
    system = _system()
    context = system.CreateDefaultContext()
    _fix_inputs(system, context, pushed, hand=hand, contact=False)
    s = _tick(system, context, 0.0)
    _fix_inputs(system, context, pushed, hand=s.hand_target, contact=True)
    _tick(system, context, 0.05)
    _fix_inputs(system, context, quiet, hand=s.hand_target, contact=True)
    assert _tick(system, context, 0.1).mode == HandMode.RELEASING
    with pytest.raises(ConfigError, match="release_hold_s=-1"):
        _system(release_hold_s=-1.0)


def test_a_plan_outside_the_friction_margin_is_solved_in_the_full_cone_and_counted():
    """With ``contact_friction_margin`` 0.5 the in-contact force QP keeps to half of mu; a
    plan whose shift along the wall only the full cone can give gets the full cone's force
    (not zero), counted in ``force_full_cone`` and not as infeasible. Checked against QP1
    by search (tests/newton_euler.py) at mu and at mu / 2: 2 cm along the wall fits half
    the cone, 8 cm only the whole one."""
    config = ContactPlannerConfig(**REACH, contact_friction_margin=0.5)
    system = HandContactPlannerSystem(_candidates(), config, mpc_period_s=0.1,
                                      horizon_steps=16, period_s=0.01)
    context = system.CreateDefaultContext()
    _fix_inputs(system, context, _plan_with_slack(-0.08, start_step=8), hand=(0, 0.3, 0.75),
                contact=False)
    s = _tick(system, context, 0.0)
    assert s.mode == HandMode.REACHING and s.chosen_index == 0
    near = _candidates()[0]
    for slack_x, time_s, full_cone in ((0.02, 0.01, 0), (0.08, 0.02, 1)):
        plan = _plan_with_slack(-0.08, start_step=0)
        slack = plan.slack.copy()
        slack[:, 0] = slack_x
        plan = replace(plan, slack=slack)
        _fix_inputs(system, context, plan, hand=near.position, contact=True)
        s = _tick(system, context, time_s)
        assert s.mode == HandMode.IN_CONTACT
        assert s.force_full_cone == full_cone and s.force_infeasible == 0
        searched = {
            mu: newton_euler.brute_force_qp1(
                MASS, plan.com_position[0], plan.com_acceleration[0, :2], near.position,
                plan.slack[0], near.rotation, mu, near.max_normal_force, config.kappa, CAP)[0]
            for mu in (near.mu, 0.5 * near.mu)}
        cost = newton_euler.force_cost(s.hand_force_desired, near.rotation, config.kappa)
        if full_cone:
            assert np.isinf(searched[0.5 * near.mu])
            assert cost == pytest.approx(searched[near.mu], rel=1e-3)
        else:
            assert cost == pytest.approx(searched[0.5 * near.mu], rel=1e-3)
            surface = s.hand_force_desired @ near.rotation
            assert max(abs(surface[0]), abs(surface[1])) <= 0.5 * near.mu * surface[2] + 1e-6
