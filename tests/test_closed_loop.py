"""The full closed loop on the humanoid: the hand saves a push that stepping
alone does not, determinism per seed, and the robustness cases.

Each simulation runs once per module (fixtures) and is 3.5 s long: the demo's push comes at
2.0 s, contact at about 2.5 s, and without the hand the robot falls at about 3.1 s.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from drake_handmpc.hand.command import HandMode
from drake_handmpc.running import closed_loop
from drake_handmpc.running.push_limits import MAX_SLIP_FRACTION
from drake_handmpc.scenarios.scenario import load_scenario
from drake_handmpc.stations.falls import FALL_REASONS, FALL_STOP_MARGIN_S, FallCriterion

DURATION_S = 3.5


def _demo(**changes):
    scenario = load_scenario(None, "default")
    scenario.simulation.duration_s = DURATION_S
    for name, value in changes.items():
        setattr(scenario, name, value)
    return scenario.validate()


@pytest.fixture(scope="module")
def hand_run():
    scenario = _demo()
    return scenario, closed_loop.run_closed_loop(scenario)


@pytest.fixture(scope="module")
def no_hand_run():
    scenario = _demo(hand_enabled=False)
    return scenario, closed_loop.run_closed_loop(scenario)


@pytest.fixture(scope="module")
def noisy_runs():
    scenario = closed_loop.robustness_scenario("sensor_noise", duration_s=DURATION_S,
                                               random_seed=7)
    first = closed_loop.run_closed_loop(scenario)
    second = closed_loop.run_closed_loop(copy.deepcopy(scenario))
    return scenario, first, second


def _case(name):
    scenario = closed_loop.robustness_scenario(name, duration_s=DURATION_S)
    return scenario, closed_loop.run_closed_loop(scenario)


def _true_cone_ratio(scenario, result, candidate_name):
    """Largest |f_t| / f_n of the true hand force on one candidate, over the samples the
    summary judges force tracking on (computed here from the log, not the summary)."""
    log = result["log"]
    index = [c.name for c in scenario.surfaces[0].candidates].index(candidate_name)
    normal = scenario.surfaces[0].candidate_normal_W(scenario.surfaces[0].candidates[index])
    mask = closed_loop.force_tracking_mask(log.times_s, log.hand_mode)
    mask &= np.round(log.chosen_contact) == index
    force = log.hand_force_true[mask]
    f_n = force @ normal
    tangential = np.linalg.norm(force - np.outer(f_n, normal), axis=1)
    loaded = f_n > 1.0
    return mask, tangential[loaded] / f_n[loaded]


def _assert_no_slip(log, mask):
    """The hand holds: the contact results' slip speed is below 1 mm/s on at least 85 % of
    the judged samples and below 10 cm/s everywhere. Measured on the 3.5 s low-friction
    case: 11.5 % of 78 samples above 1 mm/s (90th percentile 1.05 mm/s, max 15 mm/s)
    with the torso task at weight 1 and the free-arm task; 2.9 % of 68 (0.71, 9.5 mm/s)
    with the torso at 10 and no free-arm task."""
    slip = log.hand_slip_speed[mask]
    assert slip.size > 10
    assert np.mean(slip > 1e-3) <= 0.15, np.percentile(slip, [50, 90, 100])
    assert slip.max() < 0.10


# ---------------------------------------------------------------------------------------
# Helpers on hand-made logs.


def test_contact_onsets_and_tracking_mask_on_a_hand_made_mode_trace():
    t = np.arange(12) * 0.05
    mode = np.array([0, 1, 2, 2, 2, 2, 1, 2, 2, 2, 3, 0], dtype=float)
    np.testing.assert_array_equal(closed_loop.contact_onsets(mode), [2, 7])
    # Settle 0.1 s: an onset at 0.10 s is judged from 0.20 s, one at 0.35 s from 0.45 s.
    mask = closed_loop.force_tracking_mask(t, mode, settle_s=0.1)
    np.testing.assert_array_equal(np.flatnonzero(mask), [4, 5, 9])


def test_contact_metrics_on_a_hand_made_log():
    """Touches, normal RMS error and slip fraction, recomputed here by hand."""
    import types

    scenario = load_scenario(None, "default").validate()
    index = 3  # mid_low, normal +y in world
    mode = np.array([1, 2, 2, 2, 2, 3], dtype=float)
    planned = np.array([[0, 0, 0], [0, 50, 5], [0, 60, 5], [0, 60, 5], [0, 40, 0],
                        [0, 0, 0]], dtype=float)
    true = np.array([[0, 0, 0], [3, 48, 5], [1, 66, 5], [0, 57, 5], [0, 0.5, 0],
                     [0, 0, 0]], dtype=float)
    log = types.SimpleNamespace(
        hand_touches=np.array([0, 1, 1, 1, 2, 2.0]), hand_mode=mode,
        chosen_contact=np.full(6, float(index)), hand_force_true=true,
        hand_force_desired=planned, hand_force_measured=true + [0.0, 1.0, 0.0],
        hand_slipping=np.array([0, 0.002, 0, 0.0005, 0.05, 0]) > closed_loop.SLIP_SPEED_MPS)
    tracking = np.array([0, 0, 1, 1, 1, 0], dtype=bool)
    metrics = closed_loop.contact_metrics(scenario, log, tracking)
    assert metrics["contact_onsets"] == 2
    # Normal (+y) errors over the tracked samples: 6, -3, -39.5.
    assert metrics["hand_force_rms_error_n"] == pytest.approx(
        np.sqrt((36 + 9 + 39.5 ** 2) / 3))
    # Measured - planned vectors: (1, 7, 0), (0, -2, 0), (0, -38.5, 0).
    assert metrics["hand_force_rms_error_measured_n"] == pytest.approx(
        np.sqrt((1 + 49 + 4 + 38.5 ** 2) / 3))
    # Loaded IN_CONTACT samples: 1, 2, 3 (sample 4's 0.5 N is no contact); one slips.
    assert metrics["slip_fraction"] == pytest.approx(1.0 / 3.0)


# ---------------------------------------------------------------------------------------
# The headline: the hand saves the push; without it the robot falls.


def test_the_hand_is_triggered_and_the_robot_stays_up(hand_run):
    scenario, result = hand_run
    summary, log = result["summary"], result["log"]
    assert summary["error"] is None
    assert not summary["fell"], summary
    assert summary["chosen_contact"] in [c.name for c in scenario.surfaces[0].candidates]
    push_end = scenario.push.start_s + scenario.push.duration_s
    # Contact within a second of the push: the reach is started by the Stage-1 slack.
    assert push_end < summary["contact_time_s"] < push_end + 1.0
    assert summary["max_hand_force_n"] > 20.0  # the hand carried real load, N
    assert np.all(np.isfinite(log.q)) and np.all(np.isfinite(log.v))
    # Independent of the FallMonitor: the pelvis height from the floating-base
    # coordinates (q = [quaternion, x, y, z, joints]) stays above the fall threshold.
    assert np.min(log.q[:, 6]) > FallCriterion().pelvis_min_height_m
    # The planned footsteps keep 0.35 m from the wall surface (y = -0.65): y >= -0.30.
    planned = log.footstep[log.footstep[:, 2] > 0.0]
    assert planned.size and np.min(planned[:, 1]) >= -0.30 - 1e-9
    assert summary["qp_failures"] == 0 and summary["mpc_failures"] == 0
    assert summary["stage1_terminal"] == "capture" and summary["trigger"] == "slack"
    assert summary["slack_bound_m"] == scenario.mpc.max_slack_m
    # The hand was called by the slack: over the plans before contact it passed the trigger.
    assert summary["max_slack_before_contact_m"] > scenario.contact_planner.slack_trigger_threshold


def test_the_reach_time_model_predicts_the_humanoids_reach(hand_run):
    """The contact planner's reach time (distance / hand_speed + reach_delay, what N_D
    is made of) against the humanoid's own reach: from the planner's call (REACHING) to
    the first touch, within one MPC period (the resolution of N_D)."""
    from drake_handmpc.core.contacts import time_to_reach

    scenario, result = hand_run
    log = result["log"]
    times = np.asarray(log.times_s)
    mode = np.asarray(log.hand_mode).ravel()
    touches = np.asarray(log.hand_touches).ravel()
    assert np.any(mode == HandMode.REACHING) and np.any(touches > 0.5)
    call = int(np.argmax(mode == HandMode.REACHING))
    touch = int(np.argmax(touches > 0.5))
    candidates = scenario.contact_candidates()
    chosen = [c for c in candidates if c.name == result["summary"]["chosen_contact"]]
    config = scenario.contact_planner
    predicted = float(time_to_reach(chosen, np.asarray(log.palm_position)[call],
                                    config.hand_speed, config.reach_delay)[0])
    measured = float(times[touch] - times[call])
    assert abs(predicted - measured) <= scenario.mpc.period_s, (predicted, measured)


def test_demo_summary_has_null_fall_reason_and_the_normal_force_peaks_of_log_npz(
        hand_run, tmp_path):
    """The demo's own writer on the hand run: no fall gives fall_reason null; the normal
    keys are the peaks of the force components along log.npz's hand_normal (the chosen
    candidate's normal), recomputed here from the file; the norm keys stay the norms."""
    import json

    from drake_handmpc.experiments.demo import write_outputs

    scenario, result = hand_run
    write_outputs(scenario, result, tmp_path, animation=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["fell"] is False and summary["fall_reason"] is None
    assert summary["contacts_used"] == [summary["chosen_contact"]]  # one surface touched
    normal = next(c.normal for c in scenario.contact_candidates()
                  if c.name == summary["chosen_contact"])
    with np.load(tmp_path / "log.npz") as log:
        assert "fall_reason" not in log and "error" not in log  # absent, never ""
        np.testing.assert_allclose(log["hand_normal"], normal, rtol=0, atol=1e-12)
        in_contact = np.round(log["hand_mode"]) == HandMode.IN_CONTACT
        true, planned = log["hand_force_true"][in_contact], log["hand_force_desired"][in_contact]
        # No candidate chosen is NaN in the file, never the port's -1.
        chosen = log["chosen_contact"]
        assert not np.any(chosen < 0) and np.any(np.isnan(chosen)) and np.any(chosen >= 0)
    n = normal / np.linalg.norm(normal)
    assert summary["max_hand_normal_force_n"] == pytest.approx(np.max(true @ n), abs=1e-9)
    assert summary["max_planned_hand_normal_force_n"] == pytest.approx(np.max(planned @ n),
                                                                       abs=1e-9)
    assert summary["max_hand_force_n"] == pytest.approx(
        np.max(np.linalg.norm(true, axis=1)), abs=1e-9)
    # The norm is at least the normal component; the demo's force leans off the normal.
    assert summary["max_hand_force_n"] > summary["max_hand_normal_force_n"]


def test_the_same_push_without_the_hand_falls(no_hand_run, hand_run):
    scenario, result = no_hand_run
    summary, log = result["summary"], result["log"]
    assert summary["fell"], summary
    assert summary["fall_time_s"] > scenario.push.start_s
    assert summary["chosen_contact"] is None and summary["contact_time_s"] is None
    assert np.all(np.round(log.hand_mode) == 0)
    # The run stops FALL_STOP_MARGIN_S (0.2 s) after the fall: the last logged sample is
    # the stop (within one 10 ms log period), before the 3.5 s asked for (the fall at
    # 3.27 s: the stop at 3.47 s).
    assert summary["fall_reason"] in FALL_REASONS
    assert log.times_s[-1] == pytest.approx(summary["fall_time_s"] + FALL_STOP_MARGIN_S,
                                            abs=0.011)
    assert summary["sim_time_s"] < DURATION_S - 0.02
    # Nothing was tracked with the hand disabled: the hand-force metrics are null.
    assert summary["max_hand_force_n"] is None and summary["hand_force_rms_error_n"] is None
    # Pure stepping: no plan had any slack (N_D = N with the hand disabled).
    assert summary["max_slack_before_contact_m"] == 0.0
    # The fall time is the first logged sample that meets the definition, recomputed
    # here from the logged signals (and the floating base height, q[6], in the fall).
    height, flags = log.fall_signals[:, 0], log.fall_signals[:, 1]
    bad = (height < FallCriterion().pelvis_min_height_m) | (flags > 0.5)
    assert log.times_s[np.argmax(bad)] == pytest.approx(summary["fall_time_s"], abs=1e-9)
    # Same push, same start: the logs agree until the hand run starts its reach. Not
    # bit for bit: the MPC gets a different N_D (the reach time vs N) and its solver
    # takes another path to the same zero-slack plan (measured difference 4e-8); 1e-6
    # (m, rad) is far below any motion of the reach.
    hand_log = hand_run[1]["log"]
    first_reach = int(np.argmax(hand_log.hand_mode > 0.5))
    assert first_reach > 0
    np.testing.assert_allclose(log.q[:first_reach - 1], hand_log.q[:first_reach - 1],
                               atol=1e-6, rtol=0.0)


def test_a_body_contact_fall_names_the_bodies_that_touched(no_hand_run, hand_run):
    """Without the hand the demo falls onto the wall: ``fall_bodies`` names the body groups
    the logged forbidden-contact code holds at the fall; independently, SceneGraph's
    penetration query on the logged positions finds those bodies (and no other forbidden
    one) in the wall or the ground at the first logged sample from the fall on where it
    finds any (the monitor reads the plant's 1 ms contact results; the log keeps every
    10 ms, and a touch that begins between two samples shows at the next: measured 30 ms
    after the 3.17 s fall of this run)."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_handmpc.stations.falls import FALL_BODY_GROUPS
    from drake_handmpc.stations.humanoid import FOOT_BODIES, HAND_BODIES
    from drake_handmpc.stations.station import add_scenario_plant

    scenario, result = no_hand_run
    summary, log = result["summary"], result["log"]
    assert summary["fall_reason"] == "body_contact"
    builder = DiagramBuilder()
    plant, _, instance, _ = add_scenario_plant(builder, scenario)
    diagram = builder.Build()
    context = plant.GetMyMutableContextFromRoot(diagram.CreateDefaultContext())
    robot = {plant.get_body(index).name() for index in plant.GetBodyIndices(instance)}
    first = int(np.searchsorted(log.times_s, summary["fall_time_s"] - 1e-9))
    touching = set()
    for k in range(first, min(first + 5, len(log.times_s))):  # the 50 ms after the fall
        plant.SetPositions(context, log.q[k])
        query = plant.get_geometry_query_input_port().Eval(context)
        inspector = query.inspector()
        for pair in query.ComputePointPairPenetration():
            for geometry in (pair.id_A, pair.id_B):
                name = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry)).name()
                if name in robot and name not in FOOT_BODIES + HAND_BODIES:
                    touching.add(name)
        if touching:
            break
    groups = {next((g for g in FALL_BODY_GROUPS[:-1] if g in name), "other")
              for name in touching}
    assert summary["fall_bodies"] and sorted(groups) == sorted(summary["fall_bodies"])
    # The hand run did not fall: no bodies.
    assert not hand_run[1]["summary"]["fell"] and hand_run[1]["summary"]["fall_bodies"] is None


# ---------------------------------------------------------------------------------------
# Determinism and the noisy, biased wrist sensor.


def test_same_seed_same_log(noisy_runs):
    _, first, second = noisy_runs
    a, b = first["log"], second["log"]
    for name in ("q", "v", "hand_force_measured", "hand_force_desired", "hand_mode",
                 "chosen_contact", "com_desired"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    timing = {"wall_time_s", "real_time_factor"}
    assert ({k: v for k, v in first["summary"].items() if k not in timing}
            == {k: v for k, v in second["summary"].items() if k not in timing})


def test_a_noisy_biased_sensor_still_recovers(noisy_runs):
    scenario, result, _ = noisy_runs
    summary, log = result["summary"], result["log"]
    assert not summary["fell"], summary
    assert summary["chosen_contact"] != ""
    # The configured error model is really in the measurement: over the samples with no
    # contact, measured - true = bias + noise. 2 N noise, ~300 samples per axis: the mean
    # is within 4 sigma / sqrt(300) = 0.46 N of the bias, the std within 15 % of 2 N.
    error = (log.hand_force_measured - log.hand_force_true)[np.round(log.hand_mode) == 0]
    assert error.shape[0] > 200
    sensor = scenario.simulation
    assert sensor.hand_force_noise_std_n == 2.0
    np.testing.assert_allclose(error.mean(axis=0), sensor.hand_force_bias_n, atol=0.46)
    np.testing.assert_allclose(error.std(axis=0), sensor.hand_force_noise_std_n, rtol=0.15)


# ---------------------------------------------------------------------------------------
# Robustness cases.


@pytest.fixture(scope="module")
def low_friction_run():
    return _case("low_friction")


def _desired_cone_ratio(scenario, log, index):
    """|f_tangential| / f_n of the planner's desired force on candidate ``index`` while
    IN_CONTACT there, over the samples with f_n > 1e-6 N. The desired force is what the
    controller is told to apply; nothing downstream clips it, so a planner that leaves its
    pyramid shows here (unlike in the true force, which Drake's Coulomb model keeps in the
    real cone whatever the controller does)."""
    normal = scenario.surfaces[0].candidate_normal_W(scenario.surfaces[0].candidates[index])
    holding = (np.round(log.hand_mode) == HandMode.IN_CONTACT) & (
        np.round(log.chosen_contact) == index)
    desired = log.hand_force_desired[holding]
    desired_n = desired @ normal
    desired_t = np.linalg.norm(desired - np.outer(desired_n, normal), axis=1)
    active = desired_n > 1e-6
    return desired_t[active] / desired_n[active]


def test_low_friction_candidate_is_avoided_and_the_hand_does_not_slip(low_friction_run):
    """The grippy patch is chosen, the planner's commanded force stays in its pyramid, and
    the hand holds (slip speed from the contact results, a physical quantity). Fails if the
    planner takes the slippery patch, commands a force outside the cone, or the hand
    slides."""
    scenario, result = low_friction_run
    summary, log = result["summary"], result["log"]
    assert summary["error"] is None
    assert summary["contacts_used"] == ["grippy"], summary
    index = [c.name for c in scenario.surfaces[0].candidates].index("grippy")
    mu = scenario.surfaces[0].candidates[index].mu
    # |f_b|, |f_t| <= mu f_n implies |f_tangential| <= sqrt(2) mu f_n (measured max: 0.76).
    ratio = _desired_cone_ratio(scenario, log, index)
    assert ratio.size > 10
    assert ratio.max() <= np.sqrt(2.0) * mu + 1e-6
    mask, _ = _true_cone_ratio(scenario, result, "grippy")
    assert mask.sum() > 10
    _assert_no_slip(log, mask)
    assert not summary["fell"], summary


@pytest.fixture(scope="module")
def rotated_run():
    return _case("rotated")


def test_rotated_surfaces_are_used_with_their_own_normal(rotated_run):
    scenario, result = rotated_run
    summary, log = result["summary"], result["log"]
    assert summary["error"] is None
    chosen = summary["chosen_contact"]
    assert chosen.startswith("rotated_"), summary
    index = [c.name for c in scenario.surfaces[0].candidates].index(chosen)
    normal = scenario.surfaces[0].candidate_normal_W(scenario.surfaces[0].candidates[index])
    # The surface really is rotated by 30 degrees from the wall's normal (+y).
    assert np.degrees(np.arccos(normal @ [0.0, 1.0, 0.0])) == pytest.approx(30.0, abs=1e-9)
    # The planner's force respects the rotated surface's pyramid (|f_b|, |f_t| <= mu f_n
    # implies |f_tangential| <= sqrt(2) mu f_n), not the wall's.
    ratio = _desired_cone_ratio(scenario, log, index)
    assert ratio.size > 10
    assert ratio.max() <= np.sqrt(2.0) * scenario.surfaces[0].candidates[index].mu + 1e-6
    # The true force, judged against the rotated normal, on a non-empty sample set: it
    # would lean past the cone if the simulated patch were not the rotated one.
    _, ratio = _true_cone_ratio(scenario, result, chosen)
    assert ratio.size > 10
    assert ratio.max() <= 1.0 + 1e-6
    # The hand holds on the tilted patch: slip (contact results' slip speed above 1 mm/s)
    # on no more loaded contact samples than a recovery within limits allows
    # (push_limits.MAX_SLIP_FRACTION), recomputed here from the log. Measured on the 6 s
    # case: 1.4 % (1 of 74 samples; 0 % with the previous reach-time model, 1.9 % with
    # contact_kp 100, 24 % without the palm held along the patch).
    holding = ((np.round(log.hand_mode) == HandMode.IN_CONTACT)
               & (np.linalg.norm(log.hand_force_true, axis=1) > 1.0))
    assert holding.sum() > 10
    slip_fraction = float(np.mean(log.hand_slip_speed[holding] > 1e-3))
    assert slip_fraction == pytest.approx(summary["slip_fraction"])
    assert slip_fraction <= MAX_SLIP_FRACTION, slip_fraction
    assert not summary["fell"], summary


def test_no_reachable_candidate_means_stepping_alone_without_a_crash():
    scenario, result = _case("unreachable")
    summary, log = result["summary"], result["log"]
    assert summary["error"] is None
    assert np.all(np.round(log.chosen_contact) == -1)
    assert np.all(np.round(log.hand_mode) == 0)
    # The run completes: to its end, or (stepping alone falls to this push, as without
    # the hand) to 0.2 s past its fall, where the monitor stops it.
    end = summary["fall_time_s"] + FALL_STOP_MARGIN_S if summary["fell"] else DURATION_S
    assert np.all(np.isfinite(log.q)) and log.sim_time_s == pytest.approx(end, abs=1e-6)
    assert summary["mpc_failures"] == 0
    # No controller failure up to the fall (the recovery rule's, push_limits); after it,
    # with the torso on the wall, the QP may fail (measured: 9 ticks from 52 ms after the
    # 3.17 s fall with the elbow rows, each a QP that failed with and without them, held
    # or replaced by gravity compensation; none without the rows, which fall at 3.27 s).
    first_failure = summary["qp_first_failure_time_s"]
    assert first_failure is None or (summary["fell"] and first_failure > summary["fall_time_s"])


# ---------------------------------------------------------------------------------------
# The candidate patches' simulated friction.


def test_patch_friction_combines_to_the_surface_mu_as_drake_combines_it():
    from pydrake.multibody.plant import (
        CalcContactFrictionFromSurfaceProperties,
        CoulombFriction,
    )

    from drake_handmpc.environment.surface import surface_friction

    for hand_mu, surface_mu in ((1.0, 0.1), (1.0, 1.0), (0.8, 1.5), (0.5, 0.05)):
        patch = surface_friction(hand_mu, surface_mu)
        combined = CalcContactFrictionFromSurfaceProperties(
            CoulombFriction(hand_mu, hand_mu), CoulombFriction(patch, patch))
        assert combined.static_friction() == pytest.approx(surface_mu, rel=1e-12)
    from drake_handmpc.core.errors import ConfigError

    with pytest.raises(ConfigError, match="mu"):
        surface_friction(1.0, 2.0)


def test_push_recovery_scenario_places_the_wall_and_picks_the_hand():
    """The push sweeps' entry (no simulation): wall plane, its normal toward the robot,
    the hand on the wall's side, the footstep half-plane at the clearance."""
    from drake_handmpc.core.config import PushConfig
    from drake_handmpc.core.errors import ConfigError

    push = PushConfig(force_n=100.0, start_s=2.1, duration_s=0.1, direction=[0.0, 1.0])
    left = closed_loop.push_recovery_scenario(wall_y_m=0.7, push=push, mu=0.8,
                                              foot_clearance_m=0.3)
    np.testing.assert_allclose(left.surfaces[0].rotation_WA()[:, 0], [0.0, -1.0, 0.0], atol=1e-12)
    assert left.hand.side == "left" and left.surfaces[0].friction_mu == 0.8
    assert all(c.mu == 0.8 for c in left.surfaces[0].candidates)
    # Default duration: push end (2.2 s) + 3 s.
    assert left.simulation.duration_s == pytest.approx(5.2, abs=1e-12)
    (plane,) = left.environment().no_step_half_planes()
    # n . p >= n . p_wall + clearance with n = -y: -y >= -0.7 + 0.3, i.e. y <= 0.4.
    np.testing.assert_allclose(plane.normal_xy, [0.0, -1.0], atol=1e-12)
    assert plane.offset_m == pytest.approx(-0.4, abs=1e-12)
    right = closed_loop.push_recovery_scenario(wall_y_m=-0.65, push=push, hand_enabled=False)
    assert right.hand.side == "right" and not right.hand_enabled
    for candidate in right.surfaces[0].candidates:  # every candidate on the wall face y = -0.65
        assert right.surfaces[0].candidate_position_W(candidate)[1] == pytest.approx(
            -0.65, abs=1e-12)
    with pytest.raises(ConfigError, match="wall_y_m"):
        closed_loop.push_recovery_scenario(wall_y_m=0.0, push=push)
    with pytest.raises(ConfigError, match="not both"):
        closed_loop.run_closed_loop(right, wall_y_m=0.5, push=push)
    short = closed_loop.push_recovery_scenario(wall_y_m=-0.65, push=push, duration_s=2.5)
    with pytest.raises(ConfigError, match="past the push"):
        closed_loop.run_closed_loop(short)


def test_demo_cli_writes_its_outputs(tmp_path):
    """``drake-handmpc demo --no-hand``, cut short: every file, the summary keys, exit 0
    (the no-hand run's fall is its expected outcome)."""
    import json

    from PIL import Image

    from drake_handmpc.cli import main

    out = tmp_path / "demo"
    assert main(["demo", "--no-hand", "--out", str(out), "--duration", "3.5", "--fps", "5",
                 "--no-progress"]) == 0
    from drake_handmpc.rendering.render import render_available

    names = ["log.npz", "summary.json", "fig5.png", "com_tracking.png", "footsteps.png",
             "demo.gif", "run.json", "scenario.yaml"] + (
                 ["demo.mp4"] if render_available()[0] else [])
    for name in names:
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    for key in ("fell", "chosen_contact", "contact_time_s", "max_hand_force_n",
                "hand_force_rms_error_n", "real_time_factor"):
        assert key in summary, key
    assert summary["fell"] and not summary["hand_enabled"]
    from drake_handmpc.running import run_folder

    run_folder.check_summary(summary)  # the shared keys, null for none
    assert summary["command"] == "demo" and summary["max_hand_force_n"] is None
    assert summary["sim_time_s"] <= summary["fall_time_s"] + 0.5  # stopped at the fall
    run_record = json.loads((out / "run.json").read_text())
    assert run_record["command"] == "demo" and run_record["exit_code"] == 0
    with Image.open(out / "demo.gif") as gif:
        # The video reaches the fall: frames on the 5 fps clock up to the fall time, plus
        # the fall's own sample when it is off the clock; the GIF has every second one
        # and the last.
        fall = summary["fall_time_s"]
        frames = int(fall * 5 + 1e-9) + 1 + (abs(fall * 5 - round(fall * 5)) > 1e-6)
        assert gif.n_frames == (frames + 1) // 2 + (frames % 2 == 0)


def test_demo_default_run_recovers_with_the_hand(tmp_path):
    """The main job as a user runs it (shipped default scenario, full duration), figures
    only: the robot stays up and the hand was used."""
    import json

    from drake_handmpc.cli import main

    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--no-animation", "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["fell"]
    assert summary["chosen_contact"] is not None and summary["contact_time_s"] is not None
    # One touch per planned contact and one contact in the recovery (the release hold:
    # without it 5 touches in 3 planned contacts), within the contact's limits.
    assert summary["contact_onsets"] == summary["contact_episodes"] == 1, summary
    assert summary["recovered_within_limits"] and summary["limit_reason"] == "none"
    # Its right arm stays out of the wall (4.4 cm at the closest, 2.73 s).
    assert 0.0 < summary["arm_surface_gap_min_m"] < 0.1


# ---------------------------------------------------------------------------------------
# The holding preload under light load.


def test_the_holding_preload_keeps_the_palm_from_creeping_as_the_plan_tapers_off():
    """The push sweep's 0-step wall at gait phase 0.4, 100 N: the hand's plan tapers off
    below 3 N before the release. Without the elbow rows (the controller the 10 N default
    was chosen on) a 3 N preload lets the palm creep along the wall (the arm's own force
    along it exceeds mu times the normal force): measured on this shortened run 14 % of
    the loaded samples (7.6 % over the sweep's longer window), over the recovery rule's
    5 %; with the default 10 N it holds (0 %). With the rows, which keep the elbow from
    swinging out along the wall, both hold on this run (0 %; over the longer window 0.85 %
    at 3 N)."""
    from drake_handmpc.sweeps.push import case_scenario, make_push_case

    case = make_push_case(plant="humanoid", recovery_steps=0, gait_phase=0.4, settle_s=1.6)
    slip = {}
    for rows in (False, True):
        for preload in (3.0, None):
            scenario = case_scenario(case, 100.0)
            scenario.whole_body.arm_clearance.enabled = rows
            if preload is not None:
                scenario.hand.contact_phase.hold_force_n = preload
            summary = closed_loop.run_closed_loop(scenario.validate())["summary"]
            assert not summary["fell"] and summary["contact_episodes"] >= 1, summary
            slip[rows, preload] = summary["slip_fraction"]
    assert slip[False, 3.0] > MAX_SLIP_FRACTION, slip
    assert slip[False, None] <= MAX_SLIP_FRACTION, slip
    assert slip[True, 3.0] <= MAX_SLIP_FRACTION and slip[True, None] <= MAX_SLIP_FRACTION, slip


def _release_tracking_error(log, window_s=0.3):
    """(release time, largest |v_y - v_y,desired| of the CoM over ``window_s`` after it)
    for the first release (hand mode RELEASING), m/s."""
    mode = np.round(log.hand_mode).ravel()
    release = int(np.flatnonzero(mode == HandMode.RELEASING)[0])
    t = log.times_s
    window = (t >= t[release]) & (t <= t[release] + window_s)
    return float(t[release]), float(np.max(np.abs(log.com[window, 4]
                                                 - log.com_desired[window, 4])))


@pytest.mark.parametrize("retract_s", [0.5, 0.0], ids=["retracting", "jumping"])
def test_a_smooth_retraction_keeps_the_low_friction_case_to_one_contact(retract_s):
    """The whole 6 s of the low-friction case. With the palm retracting over 0.5 s (the
    default) the CoM's lateral velocity stays within 5 mm/s of its plan after the release
    and the hand touches once in one contact; with the target jumping to the rest point
    the arm's swing costs the CoM 0.055 m/s within 20 ms of the release and the hand is
    called back (2 contacts; measured)."""
    scenario = closed_loop.robustness_scenario("low_friction", duration_s=6.0)
    scenario.hand.contact_phase.retract_s = retract_s
    summary, log = (lambda r: (r["summary"], r["log"]))(closed_loop.run_closed_loop(scenario))
    assert not summary["fell"] and summary["contacts_used"][0] == "grippy", summary
    released, error = _release_tracking_error(log)
    assert 3.2 < released < 3.5, released
    if retract_s:
        assert error < 0.01, error
        assert (summary["contact_onsets"], summary["contact_episodes"]) == (1, 1), summary
    else:
        assert error > 0.03, error
        assert summary["contact_episodes"] >= 2, summary
