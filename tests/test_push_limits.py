"""The recovery rule and the limit classifier of a push sweep, on small constructed runs.

One constructed run per reason the classifier names; the signals are what the sweep
records (``push_limits.run_signals``), built by hand.
"""

from __future__ import annotations

import types

import numpy as np
import pytest
from push_records import push_record  # tests/push_records.py

from drake_handmpc.hand.command import HandMode
from drake_handmpc.running import push_limits as pl


def _signals(**changes) -> dict:
    """A clean recovery: pushed at 2.0 s, the hand in contact at 2.5 s within its limit."""
    base = {
        "plant": "humanoid", "hand_enabled": True, "push_start_s": 2.0, "push_end_s": 2.1,
        "fell": False, "fall_time_s": None, "fall_reason": "",
        "triggered_time_s": 2.2, "contact_time_s": 2.5, "loaded_contact_time_s": 2.51,
        "hand_force_ratio_max": 0.5, "hand_over_limit_time_s": None,
        "hand_at_limit_time_s": None, "slip_fraction": 0.01, "hand_slip_time_s": 2.9,
        "no_candidate": False, "softened_plans": 0, "softened_time_s": None,
        "stage1_failures": 0, "controller_failures": 0, "torque_limit_time_s": None,
        "arm_surface_gap_min_m": 0.04, "arm_in_surface_time_s": None,
    }
    base.update(changes)
    return base


FELL = {"fell": True, "fall_time_s": 3.0, "fall_reason": "pelvis_low"}

CASES = {
    # reason: the constructed run (a fall at 3.0 s unless said otherwise)
    "none": _signals(),
    "controller_qp_failure": _signals(**FELL, controller_failures=2,
                                      hand_over_limit_time_s=2.6, hand_force_ratio_max=1.2),
    "stage1_failure": _signals(**FELL, stage1_failures=1),
    # Over the limit without falling: survived, not within limits.
    "hand_force_limit": _signals(hand_force_ratio_max=1.3, hand_over_limit_time_s=2.7,
                                 softened_time_s=2.1),
    "hand_slip": _signals(**FELL, slip_fraction=0.2, hand_slip_time_s=2.6,
                          torque_limit_time_s=2.8),
    "torque_limit": _signals(**FELL, torque_limit_time_s=2.4, softened_time_s=2.1),
    # The elbow 2 cm inside the wall from 2.45 s, before the hand slips: survived, not
    # within limits.
    "arm_in_surface": _signals(arm_surface_gap_min_m=-0.02, arm_in_surface_time_s=2.45,
                               slip_fraction=0.2, hand_slip_time_s=2.6),
    "no_feasible_candidate": _signals(**FELL, triggered_time_s=None, contact_time_s=None,
                                      loaded_contact_time_s=None, no_candidate=True,
                                      hand_force_ratio_max=None, slip_fraction=None),
    "hand_not_triggered": _signals(**FELL, triggered_time_s=None, contact_time_s=None,
                                   loaded_contact_time_s=None, hand_force_ratio_max=None,
                                   slip_fraction=None),
    # Touching 20 ms before the fall but never loaded: late.
    "hand_late": _signals(**FELL, contact_time_s=2.98, loaded_contact_time_s=None,
                          softened_time_s=2.1),
    "softened_plan": _signals(**FELL, softened_time_s=2.1),
    "pelvis_drop": _signals(**FELL),
    "body_contact": _signals(fell=True, fall_time_s=3.0, fall_reason="body_contact"),
    "capture_point": _signals(plant="lipm", hand_enabled=False, fell=True, fall_time_s=3.0,
                              fall_reason="capture_point", triggered_time_s=None,
                              contact_time_s=None, loaded_contact_time_s=None,
                              hand_force_ratio_max=None, slip_fraction=None),
    "simulation_error": _signals(fell=True, fall_time_s=3.0, fall_reason="simulation_error"),
}


def test_every_reason_has_a_constructed_run():
    assert set(CASES) == set(pl.LIMIT_REASONS)


@pytest.mark.parametrize("reason", sorted(CASES))
def test_classifier_names_what_failed_first(reason):
    result = pl.classify_limit(CASES[reason])
    assert result["reason"] == reason
    assert result["reason"] in pl.LIMIT_REASONS
    assert (result["events"] == []) == (reason == "none")


def test_classifier_orders_the_events_it_finds():
    # Slip from 2.6 s, a torque limit from 2.8 s, a softened plan at 2.1 s, the fall at
    # 3.0 s: physical limits by time, then the softened plan, then the fall.
    events = pl.classify_limit(CASES["hand_slip"])["events"]
    assert [e["reason"] for e in events] == ["hand_slip", "torque_limit", "pelvis_drop"]
    assert [e["time_s"] for e in events] == [2.6, 2.8, 3.0]
    events = pl.classify_limit(CASES["hand_late"])["events"]
    assert [e["reason"] for e in events] == ["hand_late", "softened_plan", "pelvis_drop"]
    # A limit reached after the fall is not what failed first.
    late_torque = _signals(**FELL, torque_limit_time_s=3.1)
    assert pl.classify_limit(late_torque)["reason"] == "pelvis_drop"
    # Nor is a controller failure after it (the run goes on past the fall); one before
    # it takes its place among the physical limits by its time: after a torque limit
    # held from 2.2 s, a QP failing at 2.4 s is not what failed first; before it, it is.
    late_failure = _signals(**FELL, controller_failures=3, controller_failure_time_s=3.05)
    assert pl.classify_limit(late_failure)["reason"] == "pelvis_drop"
    collapse = _signals(**FELL, controller_failures=3, controller_failure_time_s=2.4,
                        torque_limit_time_s=2.2)
    assert pl.classify_limit(collapse)["events"][:2] == [
        {"reason": "torque_limit", "time_s": 2.2},
        {"reason": "controller_qp_failure", "time_s": 2.4}]
    early_failure = _signals(**FELL, controller_failures=3, controller_failure_time_s=2.1,
                             torque_limit_time_s=2.2)
    assert pl.classify_limit(early_failure)["events"][:2] == [
        {"reason": "controller_qp_failure", "time_s": 2.1},
        {"reason": "torque_limit", "time_s": 2.2}]
    at_once = _signals(**FELL, controller_failures=1, controller_failure_time_s=2.2,
                       torque_limit_time_s=2.2)
    assert pl.classify_limit(at_once)["reason"] == "controller_qp_failure"
    # At 99 % of the limit counts only in a run that fell (the reduced hand clamps there).
    at_limit = _signals(hand_force_ratio_max=1.0, hand_at_limit_time_s=2.7)
    assert pl.recovery_verdict(at_limit)["within_limits"]
    assert pl.classify_limit({**at_limit, **FELL})["reason"] == "hand_force_limit"


def test_recovery_rule_brackets():
    assert pl.recovery_verdict(CASES["none"]) == {
        "survived": True, "within_limits": True, "violations": []}
    # 1.0x the limit is within it; 1.01x is not; the rule is the limit itself.
    assert pl.recovery_verdict(_signals(hand_force_ratio_max=1.0))["within_limits"]
    over = pl.recovery_verdict(_signals(hand_force_ratio_max=1.01))
    assert over["survived"] and not over["within_limits"]
    assert over["violations"] == ["hand_force_over_limit"]
    # 5 % slip is within the rule, 5.1 % is not.
    assert pl.recovery_verdict(_signals(slip_fraction=0.05))["within_limits"]
    assert pl.recovery_verdict(_signals(slip_fraction=0.051))["violations"] == ["hand_slip"]
    fell = pl.recovery_verdict(_signals(**FELL))
    assert not fell["survived"] and fell["violations"] == ["fell"]
    # An arm link touching a surface (gap 0) is within the rule; 1 mm inside is not; the
    # reduced model (no arms: None) is not judged.
    assert pl.recovery_verdict(_signals(arm_surface_gap_min_m=0.0))["within_limits"]
    assert pl.recovery_verdict(_signals(arm_surface_gap_min_m=-0.001))["violations"] == [
        "arm_in_surface"]
    assert pl.recovery_verdict(_signals(arm_surface_gap_min_m=None))["within_limits"]


def test_hand_signals_from_per_sample_arrays():
    from drake_handmpc.core.contacts import ContactCandidate, rotation_from_normal

    candidate = ContactCandidate(position=[0.0, 0.5, 1.0],
                                 rotation=rotation_from_normal([0.0, -1.0, 0.0]), mu=1.0,
                                 max_normal_force=100.0)
    times = np.arange(6) * 0.01
    mode = np.array([0, 1, 2, 2, 2, 2]) * 1.0
    chosen = np.array([-1, 0, 0, 0, 0, 0]) * 1.0
    # Force on the robot along the candidate's normal (-y): 0.5, 50, 120, 80 N.
    normal = np.array([0.0, -1.0, 0.0])
    force = np.outer([0.0, 0.0, 0.5, 50.0, 120.0, 80.0], normal)
    slipping = np.array([False, False, True, True, False, False])
    out = pl._hand_signals(times, mode, chosen, force, [candidate], slipping)
    assert out["triggered_time_s"] == 0.01 and out["contact_time_s"] == 0.02
    assert out["loaded_contact_time_s"] == 0.03  # 0.5 N at 0.02 s is below LOADED_N
    assert out["hand_force_ratio_max"] == pytest.approx(1.2, abs=1e-12)  # 120 / 100
    assert out["hand_over_limit_time_s"] == 0.04
    # Loaded samples 0.03, 0.04, 0.05 s; one slips (0.02 s is unloaded): 1 / 3.
    assert out["slip_fraction"] == pytest.approx(1.0 / 3.0, abs=1e-12)
    assert out["hand_slip_time_s"] == 0.03


def test_sustained_saturation_needs_its_duration():
    times = np.arange(10) * 0.01
    mask = np.array([0, 1, 1, 0, 1, 1, 1, 1, 1, 1], dtype=bool)
    assert pl._first_sustained_time(times, mask, 0.05) == 0.04  # 0.04 .. 0.09 s
    assert pl._first_sustained_time(times, mask, 0.01) == 0.01
    assert pl._first_sustained_time(times, mask, 0.2) is None


def test_humanoid_signals_from_a_constructed_log():
    from drake_handmpc.scenarios.scenario import load_scenario

    scenario = load_scenario(None, "default")
    candidates = scenario.contact_candidates()
    limit = candidates[0].max_normal_force
    n = 400
    times = np.arange(n) * 0.01
    mode = np.where(times >= 2.5, HandMode.IN_CONTACT, np.where(
        times >= 2.2, HandMode.REACHING, HandMode.IDLE)).astype(float)
    chosen = np.where(times >= 2.2, 0.0, -1.0)
    force = np.zeros((n, 3))
    force[times >= 2.5] = 0.5 * limit * np.asarray(candidates[0].normal)
    force[times >= 3.0] = 1.5 * limit * np.asarray(candidates[0].normal)  # over from 3.0 s
    na = 3
    limits = np.array([100.0, 50.0, 10.0])
    actuation = np.zeros((n, na))
    actuation[(times >= 2.3) & (times < 2.32), 2] = 10.0  # 20 ms: not sustained
    actuation[times >= 2.8, 1] = -50.0  # held at its limit from 2.8 s
    fall_time = 3.5
    log = types.SimpleNamespace(
        times_s=times, fell=True, fall_time_s=fall_time, fall_reason="pelvis_low",
        hand_slipping=np.zeros(n), hand_mode=mode, chosen_contact=chosen, plant="humanoid",
        hand_force_true=force, hand_planner_miqp_solves=1, hand_planner_last_reason="",
        plan_times_s=np.array([2.0, 2.1, 2.2]), plan_softened=np.array([False, True, False]),
        plan_out_of_reach=np.array([True, True, False]), plan_failed=np.zeros(3, bool),
        mpc_failures=0, qp_failures=0, qp_first_failure_time_s=None,
        gravity_fallbacks=0, torque_limits_nm=limits, actuation=actuation,
        hand_touches=np.where(times >= 2.5, 1.0, 0.0))
    # The humanoid in its nominal stance; from 2.9 s slid toward the wall until an arm
    # link is 2 cm inside it.
    from drake_handmpc.stations import arm_clearance as ac
    from drake_handmpc.stations.humanoid import kinematics_plant, nominal_positions

    plant = kinematics_plant()[0]
    boxes = scenario.environment().visual_boxes()
    q0 = nominal_positions(plant)
    clear = ac.arm_surface_gaps(q0[None, :], boxes)[0]
    inside = q0.copy()
    inside[plant.GetPositionNames(add_model_instance_prefix=False).index("pelvis_y")] -= \
        clear + 0.02
    log.q = np.where((times >= 2.9)[:, None], inside, q0)
    log.until_fall = lambda: log
    out = pl.run_signals(scenario, log)
    assert out["arm_surface_gap_min_m"] == pytest.approx(-0.02, abs=1e-9)
    assert out["arm_in_surface_time_s"] == pytest.approx(2.9)
    assert out["touches"] == 1 and out["contact_episodes"] == 1  # one touch, one contact
    assert out["fell"] and out["fall_time_s"] == fall_time
    assert out["triggered_time_s"] == pytest.approx(2.2) and out["contact_time_s"] == 2.5
    assert out["hand_force_ratio_max"] == pytest.approx(1.5, abs=1e-9)
    assert out["hand_over_limit_time_s"] == 3.0
    assert out["torque_limit_time_s"] == pytest.approx(2.8)
    assert out["softened_time_s"] == 2.1 and out["slip_fraction"] == 0.0
    assert out["out_of_reach_plans"] == 2
    # The torque limit at 2.8 s came before the arm in the wall at 2.9 s and the hand's
    # over-limit force at 3.0 s.
    assert [e["reason"] for e in pl.classify_limit(out)["events"]] == [
        "torque_limit", "arm_in_surface", "hand_force_limit", "softened_plan", "pelvis_drop"]


def test_stage1_and_controller_failures_count_only_up_to_the_fall():
    """A real log cut at its fall: a Stage-1 plan that failed after the fall (the run goes
    on past it) is not counted, one before it is, whatever the whole run's count says; the
    controller's first failed tick is passed on and judged against the fall time."""
    from drake_handmpc.running.run_log import SimulationLog
    from drake_handmpc.scenarios.scenario import load_scenario

    scenario = load_scenario(None, "default")
    scenario.hand_enabled = False  # no hand signals: the solver events and the fall alone
    times = np.arange(400) * 0.01

    def signals(plan_failed, first_failure_s):
        log = SimulationLog(
            scenario_name="default", task="demo", times_s=times, com=np.zeros((400, 6)),
            com_desired=np.zeros((400, 9)), sim_time_s=4.0, wall_time_s=1.0, fell=True,
            fall_time_s=3.5, fall_reason="pelvis_low", plan_times_s=np.array([2.0, 3.6]),
            plan_failed=np.array(plan_failed), mpc_failures=int(sum(plan_failed)),
            qp_failures=2, gravity_fallbacks=0, qp_first_failure_time_s=first_failure_s)
        return pl.run_signals(scenario, log)

    after = signals([False, True], 3.7)
    assert after["stage1_failures"] == 0 and after["controller_failure_time_s"] == 3.7
    assert pl.classify_limit(after)["reason"] == "pelvis_drop"
    before = signals([True, False], 3.0)
    assert before["stage1_failures"] == 1
    assert [e["reason"] for e in pl.classify_limit(before)["events"]] == [
        "stage1_failure", "controller_qp_failure", "pelvis_drop"]  # untimed first


def test_two_brackets_share_their_runs_and_keep_the_failing_runs(monkeypatch):
    """find_max_impulse on a stand-in plant: falls above 200 N, over its hand limit above
    120 N (the force ratio F / 100 N), so the brackets are (200, 120) N to the tolerance."""
    from drake_handmpc.sweeps import push as pr

    calls = []

    def fake_simulate_push(case, force_n):
        calls.append(force_n)
        ratio = force_n / 120.0
        signals = _signals(fell=force_n > 200.0, fall_time_s=3.0 if force_n > 200.0 else None,
                           fall_reason="pelvis_low", hand_force_ratio_max=ratio,
                           hand_over_limit_time_s=2.6 if ratio > 1.0 else None,
                           hand_at_limit_time_s=2.6 if ratio >= 0.99 else None)
        return {"fell": signals["fell"], "force_n": force_n, "impulse_ns": 0.1 * force_n,
                "sim_time_s": 3.0, **pr._judged(signals)}

    monkeypatch.setattr(pr, "simulate_push", fake_simulate_push)
    # No monotonicity grid here (its pushes would add runs): the two bisections alone.
    case = pr.make_push_case(force_max_n=400.0, force_tol_n=10.0, monotonic_grid_points=0)
    result = pr.find_max_impulse(case)
    # Survived: 0, 400, 200, 300, 250, 225, 212.5, 206.25 N -> 200 N; within limits
    # 0, 400, 200 (shared), 100, 150, 125, 112.5, 118.75 N -> 118.75 N.
    survived, within = result["survived"], result["within_limits"]
    assert survived["max_force_n"] == 200.0 and survived["first_fall_force_n"] == 206.25
    assert within["max_force_n"] == 118.75 and within["first_failure_force_n"] == 125.0
    assert len(calls) == len(set(calls)) == result["n_simulations"] == 13
    # What failed first: the fall's smallest run was over the hand limit at 2.6 s first;
    # the within-limits bracket's smallest failure survived, over the limit.
    assert survived["limit_reason"] == "hand_force_limit"
    assert survived["at_failure"]["force_n"] == 206.25 and survived["at_failure"]["fell"]
    assert within["limit_reason"] == "hand_force_limit"
    assert within["at_failure"]["force_n"] == 125.0 and not within["at_failure"]["fell"]
    # No maximum counted as recovered within limits has a hand force over its limit.
    assert within["at_max"]["signals"]["hand_force_ratio_max"] <= pl.HAND_FORCE_LIMIT_RATIO
    assert survived["at_max"]["signals"]["hand_force_ratio_max"] > pl.HAND_FORCE_LIMIT_RATIO


def _sweep_record(case, within_ns, survived_ns, reason):
    return push_record(case, within_ns, survived_ns, reason)


def test_readme_table_reads_both_brackets_and_the_reasons():
    from drake_handmpc.experiments import push_sweep
    from drake_handmpc.sweeps import push as pr
    from drake_handmpc.sweeps.push_readme import readme_table, sweep_command

    documents = []
    for plant, stage1 in (("lipm", "{}"), ("humanoid", "{contact_planner: {trigger: dcm}}")):
        cases, records = [], []
        for k in (0, 1):
            for hand in (False, True):
                # Without the hand: the strongest baseline (Stage 1 on the real foot).
                case = pr.make_push_case(plant=plant, recovery_steps=k, gait_phase=0.2,
                                         hand_enabled=hand, stage1=stage1, force_tol_n=10.0,
                                         stage1_polygon="conservative" if hand else "real")
                cases.append(case)
                # Without the hand 4 N s (both brackets); with it 10 within limits and
                # 16 survived at all: +150 % and +300 %.
                records.append(_sweep_record(case, 10.0 if hand else 4.0,
                                             16.0 if hand else 4.0,
                                             "hand_force_limit" if hand else "capture_point"))
        documents.append(push_sweep.summarize(records, cases))
    table = readme_table(documents).splitlines()
    # The humanoid first, then the reduced model; the paper's gains last.
    assert table[2].startswith("| humanoid | DCM trigger [1] | 1 (0.2) | 4.0 / 4.0 | 10.0 / 10.0 | "
                               "+150 / +150 | 4.0 / 4.0; 16.0 / 16.0; +300 / +300 | - / -; - / - | "
                               "capture point / capture point | "
                               "hand force limit / hand force limit |")
    assert table[3].startswith("| reduced model | default [2] |")
    assert table[4] == ("| paper (Fig. 4) | | | | | +233 / +156 / +13 | | +233 / +156 / +13 "
                        "| | |")
    assert table[6] == ("[1] `" + sweep_command(documents[1]) + "` (2 case-minutes)")
    assert sweep_command(documents[0]) == (
        "drake-handmpc push-sweep --plant lipm --distances 0 1 --phases 0.2 "
        "--force-max 800 --force-tol 10 --settle 3.66 "
        "--baselines strongest")  # one phase: the protocol's window; no paper-like cases
    assert sweep_command(documents[1]).endswith(
        "--stage1 '{contact_planner: {trigger: dcm}}' --baselines strongest")


def test_a_sweep_without_baselines_takes_the_default_modes_no_hand_cases():
    """The DCM sweep of the reduced model ran its hand cases only (with the hand disabled
    the contact planner is inert, so its no-hand runs are the default's): its row takes
    the default sweep's no-hand cases, cell by cell, and computes its gains over them."""
    import json
    from pathlib import Path

    from drake_handmpc.sweeps.push_readme import (
        readme_table,
        with_baselines_of,
        with_default_baselines,
    )

    root = Path(__file__).resolve().parents[1] / "docs" / "results"
    default = json.loads((root / "lipm_default" / "results.json").read_text())
    dcm = json.loads((root / "lipm_dcm" / "results.json").read_text())
    assert not any(row["n_phases_complete"] for row in dcm["per_distance"])
    merged = with_baselines_of(dcm, default)
    for mine, theirs in zip(merged["per_distance"], default["per_distance"], strict=True):
        assert mine["mean_max_impulse_without_hand_ns"] == \
            theirs["mean_max_impulse_without_hand_ns"]
        assert mine["n_phases_complete"] == theirs["n_phases_complete"] == 5
    cell = merged["cells"][0]
    hand, base = cell["with_hand"]["max_impulse_ns"], cell["without_hand"]["max_impulse_ns"]
    assert cell["improvement_percent"] == pytest.approx(100.0 * (hand - base) / base)
    rows = readme_table([default, dcm]).splitlines()
    assert "(no-hand cases: the default's)" in rows[-1] and "--baselines none" in rows[-1]
    # A default sweep at other gait phases lends its no-hand cases only to the sweeps of
    # its own phases: each hand-only sweep takes the default of its cells.
    import copy

    def shifted(document, offset, no_hand_ns=None):
        out = copy.deepcopy(document)
        for c in out["cells"]:
            c["gait_phase"] = round(c["gait_phase"] + offset, 12)
            if no_hand_ns is not None:
                c["without_hand"]["max_impulse_ns"] = no_hand_ns
        return out

    other_default, other_dcm = shifted(default, 0.1, no_hand_ns=1.0), shifted(dcm, 0.1)
    merged = dict(zip(("default", "other_default", "dcm", "other_dcm"), (
        document for document, _ in with_default_baselines(
            [default, other_default, dcm, other_dcm])), strict=True))
    for name, donor in (("dcm", default), ("other_dcm", other_default)):
        assert [c["without_hand"]["max_impulse_ns"] for c in merged[name]["cells"]] == [
            c["without_hand"]["max_impulse_ns"] for c in donor["cells"]]
    assert {c["without_hand"]["max_impulse_ns"] for c in merged["other_dcm"]["cells"]} == {1.0}
    assert "| 5 (0, 0.2, 0.4, 0.6, 0.8) |" in readme_table([default, dcm])


def test_walking_mpc_system_counts_its_softened_plans():
    """A CoM running at 1.5 m/s sideways cannot be captured by stepping within the slack
    bound (max_slack_m, 0.5 m), so its plan needs the softened retry: the system counts it
    and keeps the first plan's time (what the humanoid's limit classifier reads); a CoM at
    rest does not."""
    from pydrake.systems.analysis import Simulator

    from drake_handmpc.walking.system import WalkingMpcSystem

    system = WalkingMpcSystem.from_config()
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    system.get_reach_delay_steps_input_port().FixValue(context, np.array([16.0]))
    system.get_com_state_input_port().FixValue(context, np.array([0, 0, 0.78, 0, 0, 0.0]))
    simulator.AdvanceTo(0.05)  # the update at 0 s
    assert system.current_plan(context).status != "initial"
    assert system.softened_count(context) == 0
    assert system.first_softened_time_s(context) is None
    system.get_com_state_input_port().FixValue(context, np.array([0, 0, 0.78, 0, 1.5, 0.0]))
    simulator.AdvanceTo(0.15)  # the update at 0.1 s
    assert system.current_plan(context).softened
    assert system.softened_count(context) == 1
    assert system.first_softened_time_s(context) == pytest.approx(0.1)


def test_a_reduced_run_records_its_touches_and_planned_contacts():
    """The default lipm-push run calls the hand twice (the release and the recall of the
    README's limitations): its signals count two planned contacts, as its summary's mode
    sequence (another function over the same log) lists IN_CONTACT twice, and at least as
    many touches of the kinematic hand."""
    from drake_handmpc.running import push_limits
    from drake_handmpc.running.closed_loop import run_closed_loop
    from drake_handmpc.running.reduced_loop import lipm_push_scenario

    scenario = lipm_push_scenario()
    result = run_closed_loop(scenario)
    signals = push_limits.run_signals(scenario, result["log"])
    episodes = result["summary"]["mode_sequence"].count("IN_CONTACT")
    assert episodes == 2
    assert signals["contact_episodes"] == episodes
    assert signals["touches"] >= episodes
    assert push_limits._rising_edges([False, True, True, False, True]) == 2
    assert push_limits._rising_edges([True, False]) == 1


def test_hand_polygon_real_plans_the_hands_runs_on_the_baselines_foot():
    """``--hand-polygon real``: the hand's cases get the strongest baseline's Stage-1
    polygon (the real foot scaled by REAL_POLYGON_SCALE), the baselines are unchanged,
    and the results' settings, label and printed command say so."""
    import argparse

    import yaml

    from drake_handmpc.experiments.push_recovery import add_push_arguments, cases_from_args
    from drake_handmpc.sweeps.push_protocol import REAL_POLYGON_SCALE, TOWARD_WALL_XY
    from drake_handmpc.sweeps.push_readme import settings_label, stage1_label
    from drake_handmpc.sweeps.push_tables import grid_settings

    parser = argparse.ArgumentParser()
    add_push_arguments(parser, default_plant="lipm", default_distances=[1],
                       default_phases=[0.2], default_out="out")
    by_polygon = {}
    for polygon in ("conservative", "real"):
        args = parser.parse_args(["--hand-polygon", polygon])
        cases = cases_from_args(args, [TOWARD_WALL_XY])
        hand = [c for c in cases if c.hand_enabled]
        assert len(hand) == 1 and len(cases) == 3
        scale = (yaml.safe_load(hand[0].stage1_text()) or {}).get("mpc", {}).get(
            "support_polygon_scale")
        by_polygon[polygon] = (scale, sorted(c.stage1_text() for c in cases
                                             if not c.hand_enabled))
        settings = grid_settings(cases)
        assert settings["hand_polygon"] == polygon
    assert by_polygon["conservative"][0] is None  # the scenario's own, 0.1
    assert by_polygon["real"][0] == REAL_POLYGON_SCALE
    assert by_polygon["conservative"][1] == by_polygon["real"][1]
    assert settings_label(settings) == "hand on the real foot"
    assert stage1_label("{contact_planner: {trigger: dcm}}", "real") == \
        "hand on the real foot, DCM trigger"


def test_set_gives_every_run_its_fields_and_the_results_name_them():
    """``--set``: every case of the grid (both baselines and the hand) runs with the
    fields, beside the Stage-1 fields; the settings, the label and the printed command
    name them."""
    import argparse

    from drake_handmpc.experiments import push_sweep
    from drake_handmpc.experiments.push_recovery import add_push_arguments, cases_from_args
    from drake_handmpc.sweeps import push as pr
    from drake_handmpc.sweeps.push_protocol import TOWARD_WALL_XY
    from drake_handmpc.sweeps.push_readme import settings_label, sweep_command
    from drake_handmpc.sweeps.push_tables import grid_settings

    parser = argparse.ArgumentParser()
    add_push_arguments(parser, default_plant="humanoid", default_distances=[1],
                       default_phases=[0.2], default_out="out")
    text = "{hand: {contact_phase: {guard_deceleration_mps2: 5.0}}}"
    args = parser.parse_args(["--set", text, "--stage1", "{contact_planner: {trigger: dcm}}"])
    cases = cases_from_args(args, [TOWARD_WALL_XY])
    scenarios = [pr.case_scenario(case, 10.0) for case in cases]
    assert len(scenarios) == 3
    assert [s.hand.contact_phase.guard_deceleration_mps2 for s in scenarios] == [5.0] * 3
    assert [s.contact_planner.trigger for s in scenarios] == ["dcm"] * 3
    default = pr.case_scenario(pr.make_push_case(plant="humanoid", gait_phase=0.2), 10.0)
    assert default.hand.contact_phase.guard_deceleration_mps2 == 1.0
    settings = grid_settings(cases)
    assert settings["overrides"] == text
    assert settings_label(settings) == (
        "DCM trigger (hand.contact_phase.guard_deceleration_mps2=5.0)")
    records = [_sweep_record(case, 4.0, 4.0, "capture_point") for case in cases]
    document = push_sweep.summarize(records, cases)
    assert sweep_command(document).endswith(
        "--stage1 '{contact_planner: {trigger: dcm}}' --set "
        "'{hand: {contact_phase: {guard_deceleration_mps2: 5.0}}}'")


def test_a_bar_without_a_case_says_not_run_not_failed():
    """A sweep run without baselines has no no-hand cases: their bars say "not run"; a
    case that did not finish says "failed"; a finished one names what failed first."""
    from drake_handmpc.experiments.push_sweep import bar_label

    assert bar_label(None) == "not run"
    assert bar_label({"status": "error", "limit_reason": None}) == "failed"
    assert bar_label({"status": "ok", "limit_reason": "hand_slip"}) == "sl"
    assert bar_label({"status": "ok", "limit_reason": "none"}) == ""
