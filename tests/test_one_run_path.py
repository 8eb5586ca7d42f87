"""One run path for both plants: ``simulate`` runs either station and returns one log type
(fields a plant lacks are None), and ``summarize`` gives the same keys with one meaning
on both, each checked here against the log it came from."""

import numpy as np
import pytest

from drake_handmpc.hand.command import HandMode
from drake_handmpc.running.closed_loop import summarize
from drake_handmpc.running.reduced_loop import lipm_push_scenario
from drake_handmpc.running.run_log import SimulationLog
from drake_handmpc.running.simulation import simulate
from drake_handmpc.scenarios.scenario import load_scenario


@pytest.fixture(scope="module")
def runs():
    """The humanoid demo through its hand contact (push at 2.0 s, contact at 2.52 s) and
    the reduced push through its contact (push at 1.7 s, contact at about 2.37 s): each
    ``simulate`` then ``summarize``, what ``run_closed_loop`` does on a full-length run."""
    runs = {}
    for plant, scenario in (
            ("humanoid", load_scenario(None, "default", "{simulation: {duration_s: 2.65}}")),
            ("lipm", lipm_push_scenario(duration_s=3.0))):
        log = simulate(scenario)
        runs[plant] = (scenario, {"summary": summarize(scenario, log), "log": log})
    return runs


@pytest.mark.parametrize("plant", ["humanoid", "lipm"])
def test_simulate_returns_one_log_type_with_the_plants_fields(runs, plant):
    _, result = runs[plant]
    log = result["log"]
    assert isinstance(log, SimulationLog) and log.plant == plant
    count = len(log.times_s)
    for name, width in (("com", 6), ("com_desired", 9), ("push_force", 3),
                        ("hand_force_true", 3), ("hand_force_desired", 3),
                        ("palm_position", 3)):
        assert getattr(log, name).shape == (count, width), name
    for name in ("hand_mode", "chosen_contact", "hand_touches", "hand_slipping"):
        assert getattr(log, name).shape == (count,), name
    assert len(log.plans) == len(log.plan_times_s) == len(log.plan_slack) > 20
    humanoid_only = ("q", "v", "actuation", "hand_force_measured", "fall_signals",
                     "sole_positions", "qp_failures")
    reduced_only = ("zmp", "foot_state", "fallen", "hand_contact", "slip_count",
                    "hand_zmp_shift")
    present, absent = ((humanoid_only, reduced_only) if plant == "humanoid"
                       else (reduced_only, humanoid_only))
    for name in present:
        assert getattr(log, name) is not None, name
    for name in absent:
        assert getattr(log, name) is None, name  # absent, never zeros standing in


def test_both_plants_give_the_same_summary_keys(runs):
    keys = {plant: set(result["summary"]) for plant, (_, result) in runs.items()}
    assert keys["humanoid"] == keys["lipm"]
    # A key one plant cannot give is null there.
    lipm = runs["lipm"][1]["summary"]
    assert lipm["qp_failures"] is None and lipm["hand_force_rms_error_measured_n"] is None
    assert runs["humanoid"][1]["summary"]["slip_ticks"] is None


@pytest.mark.parametrize("plant", ["humanoid", "lipm"])
def test_the_summary_keys_mean_what_the_log_says(runs, plant):
    """contact_time_s, max_hand_force_n, in_contact_s, contact_onsets and
    mpc_softened_plans recomputed from the log by their documented definitions."""
    scenario, result = runs[plant]
    summary, log = result["summary"], result["log"]
    assert not summary["fell"]
    in_contact = np.round(log.hand_mode) == HandMode.IN_CONTACT
    assert in_contact.any()
    assert summary["contact_time_s"] == log.times_s[np.argmax(in_contact)]
    assert summary["max_hand_force_n"] == pytest.approx(
        np.max(np.linalg.norm(log.hand_force_true[in_contact], axis=1)), rel=1e-12)
    assert summary["max_hand_force_n"] > 50.0  # the hand carries load on both
    assert summary["in_contact_s"] == pytest.approx(
        np.sum(in_contact) * scenario.simulation.log_period_s)
    assert summary["contact_onsets"] == int(log.hand_touches[-1]) >= 1
    assert summary["mpc_softened_plans"] == sum(plan.softened for plan in log.plans)
    assert summary["max_slack_m"] == pytest.approx(
        max(float(np.max(np.abs(plan.slack))) for plan in log.plans), rel=1e-12)
    assert summary["mode_sequence"][:3] == ["IDLE", "REACHING", "IN_CONTACT"]


def test_a_reduced_log_round_trips_through_npz_without_the_fields_it_lacks(runs, tmp_path):
    log = runs["lipm"][1]["log"]
    path = log.save_npz(tmp_path / "log.npz")
    with np.load(path) as data:
        assert "q" not in data and "plans" not in data and "zmp" in data
        assert "zmp" in set(data["signal_names"]) and "plan_slack" not in data["signal_names"]
    loaded = SimulationLog.load_npz(path)
    assert loaded.plant == "lipm" and loaded.q is None and loaded.plans is None
    for name in ("com", "zmp", "hand_force_true", "chosen_contact", "plan_slack"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(log, name), err_msg=name)
