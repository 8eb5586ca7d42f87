"""lipm-push: the reduced closed loop with the hand (Algorithm 1) next to the default wall."""

from __future__ import annotations

import dataclasses
import math

import newton_euler  # tests/newton_euler.py
import numpy as np
import pytest

from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal
from drake_handmpc.environment import CandidateConfig, WallConfig
from drake_handmpc.hand.planner_system import HandMode
from drake_handmpc.running.closed_loop import mode_sequence, run_closed_loop
from drake_handmpc.running.reduced_loop import LOG_PERIOD_S, default_push, lipm_push_scenario

# Long enough for push (1.7-1.8 s), reach, contact, release (4.17 s with the 0.25 s
# release hold; 3.92 s without it, when 5 s was enough) and some walking after.
DURATION_S = 6.0
# Friction pyramid check on every logged force (1e-6 N).
CONE_TOLERANCE_N = 1e-6


@pytest.fixture(scope="module")
def with_hand():
    return run_closed_loop(lipm_push_scenario(push=default_push(), duration_s=DURATION_S))


@pytest.fixture(scope="module")
def without_hand():
    return run_closed_loop(lipm_push_scenario(push=default_push(), duration_s=DURATION_S,
                                              hand_enabled=False))


def test_default_push_recovered_with_the_hand_and_a_fall_without(with_hand, without_hand):
    summary = with_hand["summary"]
    assert not summary["fell"]
    assert summary["chosen_contact"] is not None
    assert summary["contact_time_s"] is not None and summary["in_contact_s"] > 0.5
    assert summary["slip_ticks"] == 0 and summary["mpc_failures"] == 0
    assert summary["max_hand_force_n"] > 50.0  # it really leans on the wall
    # The CoM stays clear of the wall (face y = 0.75, trunk 0.25 m beside the CoM).
    assert summary["max_com_y_m"] < 0.75 - 0.25
    no_hand = without_hand["summary"]
    assert no_hand["fell"] and no_hand["fall_reason"] == "capture_point"
    assert no_hand["chosen_contact"] is None and no_hand["max_hand_force_n"] is None
    # It falls before the end and the run stops there (no walking through the wall).
    assert no_hand["sim_time_s"] < DURATION_S and no_hand["max_com_y_m"] < 0.75


def test_no_hand_baseline_plans_without_any_slack(without_hand):
    """The hand disabled: N_D = N, so every S_k of every plan is exactly 0 (pure
    stepping; nothing left free for a terminal row to use)."""
    plans = without_hand["log"].plans
    assert len(plans) > 20
    assert all(plan.reach_delay_steps == plan.horizon_steps for plan in plans[1:])
    for plan in plans:
        assert np.all(plan.slack == 0.0), plan.start_time_s
    assert without_hand["summary"]["max_slack_before_contact_m"] == 0.0


def test_slack_rises_right_after_the_push_from_step_n_d(with_hand):
    """The terminal capture constraint: the plan asks for slack on the first tick after
    the push, exactly from step N_D on (before: ~1e-4 m for 0.7 s)."""
    plans = {round(p.start_time_s * 10): p for p in with_hand["log"].plans}
    before, after = plans[17], plans[18]  # 1.7 s (push onset), 1.8 s (push over)
    assert np.max(np.abs(before.slack)) < 1e-5
    delay = after.reach_delay_steps
    assert np.all(after.slack[:delay] == 0.0)
    assert np.max(np.abs(after.slack[delay:, 1])) > 0.1  # > 10 cm: needs the hand now
    # Toward the wall (+y): the hand must shift the ZMP by Delta Z = S < 0.
    assert after.slack[delay, 1] < -0.1


def test_modes_run_idle_reaching_contact_releasing_idle(with_hand):
    sequence = with_hand["summary"]["mode_sequence"]
    assert sequence[:5] == ["IDLE", "REACHING", "IN_CONTACT", "RELEASING", "IDLE"]
    assert mode_sequence([0, 0, 1, 1, 2, 3, 0]) == sequence[:5]
    # Released once the plan's slack was back below the release threshold (3 mm).
    log = with_hand["log"]
    release = with_hand["summary"]["release_time_s"]
    plan_index = np.searchsorted(log.plan_times_s, release - 1e-9) - 1
    assert np.max(np.abs(log.plan_slack[plan_index])) < 3e-3
    # ... and keeps walking in place: feet still land after the release (a foothold
    # changes), the lateral CoM speed stays a walking sway (< 0.5 m/s).
    after = log.times_s >= release
    feet = log.foot_state[after][:, :4]
    assert np.max(np.abs(feet - feet[0])) > 0.01
    assert np.max(np.abs(log.com[after, 4])) < 0.5


def desired_in_contact(log, index):
    """(M, 3) the planner's desired hand force (before ReducedHand limits it to the
    surface) on the samples where it holds candidate ``index`` IN_CONTACT."""
    modes = np.round(log.hand_mode).astype(int)
    holding = (modes == HandMode.IN_CONTACT) & (np.round(log.chosen_contact) == index)
    return log.hand_force_desired[holding]


@pytest.fixture(scope="module")
def with_hand_measured_com():
    scenario = lipm_push_scenario(push=default_push(), duration_s=DURATION_S)
    scenario.contact_planner.contact_com = "measured"
    return run_closed_loop(scenario)


def test_hand_force_inside_the_chosen_cone_and_reproduces_the_slack(with_hand_measured_com):
    """The planner's desired force (which nothing clips: ReducedHand limits only what it
    applies, and counts each limited tick as a slip) lies in the chosen candidate's
    pyramid, no tick was limited, and the applied force's ZMP shift, by Newton-Euler moment
    balance about the ground written in the test, matches the logged hand_zmp_shift and the
    slack the plan requested.

    The in-contact force QP takes the measured CoM here (``contact_com: measured``): the
    shift it plans is then the one the applied force gives at the plant's CoM. With the
    default (``plan``: the stored plan's CoM, up to 0.1 s old) the shift realized at the
    true CoM is off the requested one by up to 1.1 cm on this run (at 2.47 s).

    Fails if the planner's force leaves the pyramid (a wrong cone row), if the logged shift
    (eq. 7) is wrong, or if the applied force does not realize the requested Delta Z."""
    with_hand = with_hand_measured_com
    log, summary = with_hand["log"], with_hand["summary"]
    wall = lipm_push_scenario().environment()
    index = int(log.chosen_contact[np.argmax(log.hand_contact[:, 0] > 0.5)])
    candidate = wall.contact_candidates()[index]
    desired = desired_in_contact(log, index) @ candidate.rotation
    assert desired.shape[0] > 100 and np.max(desired[:, 2]) > 50.0
    assert np.all(desired[:, 2] >= -CONE_TOLERANCE_N)
    assert np.all(desired[:, 2] <= candidate.max_normal_force + CONE_TOLERANCE_N)
    assert np.all(np.abs(desired[:, :2]) <= candidate.mu * desired[:, 2:3] + CONE_TOLERANCE_N)
    assert summary["slip_ticks"] == 0
    # Only the chosen candidate ever pushes: zero force whenever not in contact.
    in_contact = log.hand_contact[:, 0] > 0.5
    assert np.all(log.hand_force_true[~in_contact] == 0.0)
    # Delta Z of the applied force (Newton-Euler, independent of the planner's QP) against
    # the requested Delta Z = S of the plan at that time. The planner's QP1 force
    # reproduces S exactly; the applied force follows it through a first-order
    # lag of tau = 0.02 s, and S jumps at every MPC tick (by up to 0.44 m at the
    # first plan in contact, as the push is absorbed). So compare from 3 tau = 0.06 s after
    # each tick and 0.1 s after contact, within what the lag leaves of the gap at the
    # tick, |shift(tick) - S| e^(-(t - tick) / tau), plus the desired force drifting
    # with the CoM within a tick: 1 cm.
    modes = np.round(log.hand_mode).astype(int)
    holding = in_contact & (modes == HandMode.IN_CONTACT)
    contact_start = summary["contact_time_s"]
    since_tick = np.mod(log.times_s + 1e-9, 0.1)
    settled = holding & (log.times_s >= contact_start + 0.1) & (since_tick >= 0.06 - 1e-6)
    assert settled.sum() > 50
    com = log.com
    com_xyz = np.column_stack([com[:, :2], np.full(len(com), 0.78)])
    shift = np.zeros((len(com), 2))
    for k in np.flatnonzero(in_contact):
        shift[k] = newton_euler.zmp_shift(62.5, com_xyz[k], log.com_desired[k, 6:8],
                                          log.palm_position[k], log.hand_force_true[k])
    # Two routes to one number for forces of O(100 N): round-off, 1e-9 m.
    np.testing.assert_allclose(shift, log.hand_zmp_shift, atol=1e-9)
    rows = np.searchsorted(log.plan_times_s, log.times_s - 1e-9, side="right") - 1
    for k in np.flatnonzero(settled):
        plan = log.plans[rows[k]]
        sample = int(np.clip(np.searchsorted(plan.sample_times_s, log.times_s[k] - 1e-9),
                             0, plan.horizon_steps - 1))
        requested = plan.slack[sample]
        tick = int(np.searchsorted(log.times_s, plan.start_time_s - 1e-9))
        lag = np.max(np.abs(shift[tick] - requested)) * np.exp(
            -(log.times_s[k] - log.times_s[tick]) / 0.02)
        assert np.max(np.abs(shift[k] - requested)) < 0.01 + lag, (
            log.times_s[k], shift[k], requested, lag)


def wall_with(candidates, wall_y_m=0.75) -> list:
    """The surfaces of a lipm_push scenario whose wall (face y = ``wall_y_m``, facing -y,
    10 m wide) holds these candidates, given in world at (x, wall_y_m, z)."""
    wall = WallConfig(position_m=[0.0, wall_y_m], yaw_rad=-math.pi / 2, size_m=[0.1, 10.0, 2.0],
                      candidates=[CandidateConfig(
                          name=c.name, position_m=[0.0, float(c.position[0]),
                                                   float(c.position[2])],
                          mu=c.mu, max_normal_force_n=c.max_normal_force)
                          for c in candidates])
    return [wall]


def push_run(surfaces, push, duration_s):
    return run_closed_loop(lipm_push_scenario(surfaces=surfaces, push=push,
                                              duration_s=duration_s))


def test_low_friction_candidate_next_to_a_high_friction_one():
    """mu = 0.05 cannot hold the 0.5 m shift the plan asks for within 300 N (the
    normal force alone would need m g 0.5 / 0.9 = 340 N); mu = 1 can. At equal friction
    the planner takes the point at x = -0.10 m over the one at +0.15 m (in either order
    of the list: at -0.15 / +0.15 the two cost the same to rounding and the choice is
    the rounding's), so the slippery patch there is refused for its friction alone."""
    rotation = rotation_from_normal((0.0, -1.0, 0.0))
    first, second = (-0.10, 0.75, 0.9), (0.15, 0.75, 0.9)
    grippy = ContactCandidate(second, rotation, 1.0, 300.0, "grippy")
    control = push_run(
        wall_with([ContactCandidate(first, rotation, 1.0, 300.0, "first"), grippy]),
        default_push(), duration_s=2.6)
    assert control["summary"]["contacts_used"] == ["first"]
    reversed_order = push_run(
        wall_with([grippy, ContactCandidate(first, rotation, 1.0, 300.0, "first")]),
        default_push(), duration_s=2.6)
    assert reversed_order["summary"]["contacts_used"] == ["first"]
    slippery = ContactCandidate(first, rotation, 0.05, 300.0, "slippery")
    result = push_run(wall_with([slippery, grippy]), default_push(), duration_s=3.5)
    summary = result["summary"]
    assert summary["contacts_used"] == ["grippy"]
    assert not summary["fell"] and summary["slip_ticks"] == 0
    # The planner's desired force on grippy (nothing clips it) is in grippy's pyramid.
    desired = desired_in_contact(result["log"], 1) @ grippy.rotation
    assert desired.shape[0] > 50
    assert np.all(np.abs(desired[:, :2]) <= grippy.mu * desired[:, 2:3] + CONE_TOLERANCE_N)


def test_no_reachable_candidate_means_stepping_alone():
    rotation = rotation_from_normal((0.0, -1.0, 0.0))
    far = [ContactCandidate((4.0, 0.75, 1.1), rotation, 1.0, 300.0, "far")]
    # A push stepping absorbs (60 N, see the scan in the final report): walks on.
    mild = push_run(wall_with(far), default_push(60.0), duration_s=3.0)
    assert not mild["summary"]["fell"]
    assert mild["summary"]["mode_sequence"] == ["IDLE"]
    assert mild["summary"]["miqp_solves"] == 0
    # The hand could have saved this one; without a reachable candidate it falls, cleanly.
    strong = push_run(wall_with(far), default_push(), duration_s=DURATION_S)
    assert strong["summary"]["fell"] and strong["summary"]["chosen_contact"] is None
    assert np.all(np.isfinite(strong["log"].com))
    assert np.all(strong["log"].reach_delay_steps[:, 0] == 16)  # N: no slack at all
    assert LOG_PERIOD_S > 0.0


def test_lipm_push_cli_writes_its_outputs(tmp_path, capsys):
    import json

    from drake_handmpc.cli import main

    out = tmp_path / "push"
    # Stops at the fall (~2.6 s) without the hand: a short run of the default push.
    assert main(["lipm-push", "--no-hand", "--duration", "4", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fell"] and summary["push_force_n"] == 135.0
    for key in ("chosen_contact", "max_hand_force_n", "mode_sequence", "fall_reason"):
        assert key in summary
    assert (out / "lipm_push.png").stat().st_size > 10_000
    with np.load(out / "log.npz") as log:
        assert log["hand_force_true"].shape[1] == 3
        if "chosen_contact" in log:  # no candidate is NaN in the file, never -1
            assert not np.any(log["chosen_contact"] < 0)
    printed = capsys.readouterr().out
    assert "  fell: True" in printed and "  fall_reason: capture_point" in printed


def test_peak_slack_before_contact_grows_with_the_push():
    """Metamorphic: five increasing pushes toward the wall, each needing the hand (stepping
    alone falls from 85 N). The slack of the first plan after the push (the one hand shift
    from N_D on that makes the state capturable, not the bound) strictly increases with
    the push; the hand is called on a plan whose |S| passes the trigger threshold, and the
    peak before contact (the summary's, checked against the logged plans) stays below
    50 % of the safeguard bound (kept at 0.5 m) in every recovered case (standing at
    3 s). The peak itself is not monotonic in the push: it is about the shift one or two
    MPC ticks after the threshold is passed, and a harder push passes it at an earlier
    tick, where the shift is smaller (measured: 0.074, 0.085, 0.084, 0.132 m at 90, 95,
    100, 110 N)."""
    firsts = []
    for force in (90.0, 95.0, 100.0, 110.0, 115.0):
        scenario = lipm_push_scenario(push=default_push(force), duration_s=3.0)
        result = run_closed_loop(scenario)
        summary, log = result["summary"], result["log"]
        assert summary["slack_bound_m"] == 0.5
        assert summary["stage1_terminal"] == "capture" and summary["trigger"] == "slack"
        assert summary["contact_time_s"] is not None
        push_end = scenario.push.start_s + scenario.push.duration_s
        # The plans the hand planner read before the touch: made before the planner's
        # tick (10 ms) that saw the contact.
        before = [p for p in log.plans if push_end - 1e-9 <= p.start_time_s
                  < summary["contact_time_s"] - 0.01]
        peaks = np.array([float(np.max(np.abs(p.slack))) for p in before])
        firsts.append(peaks[0])
        assert np.max(peaks) > scenario.contact_planner.slack_trigger_threshold
        assert summary["max_slack_before_contact_m"] == pytest.approx(np.max(peaks), abs=1e-9)
        if not summary["fell"]:
            assert summary["max_slack_before_contact_m"] < 0.5 * summary["slack_bound_m"]
    assert np.all(np.diff(firsts) > 0.0), firsts


def test_branch_and_bound_default_makes_the_same_choices_as_enumerate(with_hand):
    """The loop's default contact solver (branch_and_bound) and the exact reference
    (enumerate) give the same run: every summary field but the wall time, and every
    logged trajectory and plan slack, bit for bit."""
    from drake_handmpc.contact_planner import ContactPlannerConfig
    assert ContactPlannerConfig().method == "branch_and_bound"
    scenario = lipm_push_scenario(push=default_push(), duration_s=DURATION_S)
    scenario.contact_planner.method = "enumerate"
    reference = run_closed_loop(scenario)
    summary, expected = with_hand["summary"], reference["summary"]
    assert summary["miqp_solves"] >= 1 and summary["chosen_contact"] is not None
    assert set(summary) == set(expected)
    for key in summary:
        if key not in ("wall_time_s", "real_time_factor"):
            assert summary[key] == expected[key], key
    log, expected_log = with_hand["log"], reference["log"]
    for item in dataclasses.fields(log):
        if item.name in ("wall_time_s", "real_time_factor", "plans", "plan_solve_ms"):
            continue
        value, other = getattr(log, item.name), getattr(expected_log, item.name)
        assert (value is None) == (other is None), item.name
        if value is not None:
            np.testing.assert_array_equal(np.asarray(value), np.asarray(other),
                                          err_msg=item.name)


@pytest.mark.parametrize("reach_delay", [0.0, 0.29])
def test_the_reduced_hand_arrives_when_the_reach_time_model_says(reach_delay):
    """ReducedHand alone, asked to reach a wall point 0.5 m away: the contact comes at
    reach_delay + (distance - tolerance) / speed, to one 1 ms update."""
    from pydrake.common.value import AbstractValue
    from pydrake.systems.analysis import Simulator

    from drake_handmpc.hand.command import HandCommand
    from drake_handmpc.hand.reduced_hand import ReducedHand

    speed, tolerance = 2.0, 0.01
    start = np.array([0.0, 0.1, 0.4])
    point = start + np.array([0.0, 0.3, 0.4])  # 0.5 m away
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    candidate = ContactCandidate(point, rotation, mu=1.0, max_normal_force=300.0, name="c")
    hand = ReducedHand(start, hand_speed=speed, reach_delay=reach_delay,
                       contact_tolerance=tolerance)
    context = hand.CreateDefaultContext()
    command = HandCommand(mode=HandMode.REACHING, target_W=point, candidate=candidate,
                          candidate_index=0)
    hand.get_hand_command_input_port().FixValue(context, AbstractValue.Make(command))
    hand.get_shoulder_position_input_port().FixValue(context, start + [0.0, 0.0, 0.5])
    simulator = Simulator(hand, context)
    contact_s = None
    for step in range(1, 1001):
        simulator.AdvanceTo(step * 1e-3)
        if hand.get_hand_contact_output_port().Eval(context)[0] > 0.5:
            contact_s = step * 1e-3
            break
    expected = reach_delay + (0.5 - tolerance) / speed
    assert contact_s is not None and abs(contact_s - expected) <= 1.5e-3, (contact_s, expected)


def test_the_lateral_path_term_walks_the_feet_back_and_the_hand_is_called_once():
    """135 N over 12 s. With the paper's velocity-only cost the feet walk on where the
    recovery put them (the wall-side foot on the no-step line at y = 0.40 m, the other at
    the minimum width, 0.25 m) and every sway toward the wall calls the hand again (4
    calls, measured); with ``mpc.lateral_path_weight`` 1e4 the far foot steps out, both
    feet go back toward their places beside the path (+-0.1 m about y = 0) and the hand is
    called once (the mid point of the feet ends at 0.09 m, measured)."""
    calls, mid = {}, {}
    for weight in (0.0, 1e4):
        scenario = lipm_push_scenario(push=default_push(135.0), duration_s=12.0)
        scenario.mpc = dataclasses.replace(scenario.mpc, lateral_path_weight=weight)
        result = run_closed_loop(scenario)
        summary, log = result["summary"], result["log"]
        assert not summary["fell"]
        calls[weight] = summary["contact_episodes"]
        feet = log.foot_state[-1]  # left x, y, right x, y, left down, right down
        mid[weight] = 0.5 * (feet[1] + feet[3])
    assert calls[0.0] >= 3 and mid[0.0] > 0.3, (calls, mid)
    assert calls[1e4] == 1 and mid[1e4] < 0.15, (calls, mid)
