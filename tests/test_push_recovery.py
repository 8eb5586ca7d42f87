"""Push-recovery experiments: the bisection brackets the fall, the wall distances, both commands.

The closed loop is the real reduced one (``run_closed_loop`` on ``plant: lipm``:
Stage-1 MPC, LIPM plant, hand planner, reduced hand). Runs are kept short: the push comes at the
wall-side (left) foot's first lift-off (gait phase 0, t = 2.1 s on the reduced model)
and a fall must show within 1.0-1.5 s after it, 3.2-3.7 s simulated per run.
"""

from __future__ import annotations

import csv
import json
import math
import pickle

import numpy as np
import pytest
from push_records import push_record  # tests/push_records.py

from drake_handmpc import cli
from drake_handmpc.core.config import GaitConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.running import push_limits
from drake_handmpc.sweeps import make_case
from drake_handmpc.sweeps import push as pr
from drake_handmpc.sweeps import push_protocol as pp

# Short runs: push at t = 2.1 s (phase 0: the left, wall-side foot lifts off), falls judged
# until 2.1 + 0.1 + 1.5 = 3.7 s.
SHORT = {"gait_phase": 0.0, "settle_s": 1.5}


# --------------------------------------------------------------------------- wall distances


def _greedy_wall_side_steps(wall_y_m: float, gait: GaitConfig, clearance_m: float) -> int:
    """Independent count: walk the feet toward the wall as far as the gait limits allow.

    Alternate steps starting with the far (right) foot, each foot going as far
    toward +y as its width limits and the no-step half-plane y <= wall - clearance
    allow; count the left-foot steps that gain at least half a stride's gain.
    """
    limit = wall_y_m - clearance_m
    left, right = 0.5 * gait.nominal_step_width_m, -0.5 * gait.nominal_step_width_m
    threshold = 0.5 * (gait.max_step_width_m - gait.min_step_width_m)
    count = 0
    for _ in range(10):
        right = min(left - gait.min_step_width_m, limit)  # the far foot steps in
        new_left = min(right + gait.max_step_width_m, limit)
        if new_left - left >= threshold - 1e-12:
            count += 1
        left = max(left, new_left)
    return count


def test_wall_distances_allow_zero_one_two_full_steps():
    gait = GaitConfig()
    # y0 = 0.2 / 2 = 0.1 m, clearance 0.35 m, gain 0.4 - 0.15 = 0.25 m:
    # 0.1 + 0.35 + k 0.25 = 0.45, 0.70, 0.95 m.
    expected = {0: 0.45, 1: 0.70, 2: 0.95}
    for k, wall_y in expected.items():
        assert pp.wall_y_for_recovery_steps(k) == pytest.approx(wall_y, abs=1e-12)
        assert pp.recovery_steps_allowed(pp.wall_y_for_recovery_steps(k)) == k
        assert _greedy_wall_side_steps(wall_y, gait, pr.FOOT_CLEARANCE_M) == k
        # 1 cm closer, the k-th step no longer fits in full (the greedy walk
        # still counts it as a step when it gains >= g/2, so only check the rule).
        if k > 0:
            assert pp.recovery_steps_allowed(wall_y - 0.01) == k - 1
        # 1 cm farther does not allow another full step.
        assert pp.recovery_steps_allowed(wall_y + 0.01) == k
        assert _greedy_wall_side_steps(wall_y + 0.01, gait, pr.FOOT_CLEARANCE_M) == k
    with pytest.raises(ConfigError, match="wall_y_m=0.3"):
        pp.recovery_steps_allowed(0.3)  # the nominal left foot (0.1) is 0.2 < 0.35 from it
    wide = GaitConfig(max_step_width_m=0.5)  # gain 0.35 m: 0.1 + 0.35 + 0.35 = 0.80 m
    assert pp.wall_y_for_recovery_steps(1, wide) == pytest.approx(0.80, abs=1e-12)


def test_count_steps_toward_wall_on_a_hand_made_log():
    # Left y: 0.1 -> 0.2 (0.10 < g/2 = 0.125: not a recovery step) -> 0.35 (0.15: one).
    feet = np.zeros((6, 6))
    feet[:, 1] = [0.1, 0.1, 0.2, 0.2, 0.35, 0.35]
    times = np.arange(6) * 0.5
    assert pp.count_steps_toward_wall(feet) == 1
    assert pp.count_steps_toward_wall(feet, times_s=times, before_s=1.9) == 0


@pytest.mark.parametrize("recovery_steps", [0, 1])
def test_pushed_run_steps_toward_the_wall_only_where_the_distance_allows(recovery_steps):
    # Push toward the wall at the left (wall-side) foot's lift-off (phase 0, t = 2.1 s),
    # hand disabled, run past the left touchdown at 3.1 s. On the 0-step wall the left
    # foot cannot move toward the wall at all; on the 1-step wall it takes one step
    # and lands inside the no-step half-plane y <= wall - 0.35.
    case = pr.make_push_case(recovery_steps=recovery_steps, gait_phase=0.0, hand_enabled=False,
                             settle_s=1.1)
    assert case.push_start_s == pytest.approx(2.1, abs=1e-12)
    from drake_handmpc.core.config import PushConfig
    from drake_handmpc.environment import only_surface, place_wall
    from drake_handmpc.running.reduced_loop import lipm_push_scenario
    from drake_handmpc.running.simulation import simulate

    push = PushConfig(force_n=60.0, start_s=case.push_start_s, duration_s=0.1,
                      direction=[0.0, 1.0])
    scenario = lipm_push_scenario(push=push, hand_enabled=False, duration_s=case.duration_s)
    place_wall(only_surface(scenario.surfaces, "wall"), case.wall_y_m)
    log = simulate(scenario)
    left_y = log.foot_state[:, 1]
    limit = case.wall_y_m - case.foot_clearance_m
    assert np.all(left_y <= limit + 1e-9)  # the half-plane holds (MPC hard constraint)
    assert pp.count_steps_toward_wall(log.foot_state) == recovery_steps
    # The touchdown record counts the same steps and sees the half-plane where it binds.
    record = pp.stepping_record(
        pp.touchdowns_from_log(log, (0.0, 1.0)), wall_side="left",
        wall_y_m=case.wall_y_m, foot_clearance_m=case.foot_clearance_m,
        push_start_s=case.push_start_s, contact_time_s=None)
    assert record["steps_toward_wall"] == recovery_steps
    (landing,) = [f for f in record["footsteps"] if f["foot"] == "wall"]
    assert landing["time_s"] == pytest.approx(3.1, abs=0.011)  # 2.1 + 1.0 s single support
    assert landing["at_wall_limit"] == (recovery_steps == 0 or landing["y_m"] >= limit - 5e-3)
    if recovery_steps == 1:
        # The step went as far as the gait allows from the right foot (0.4 m width)
        # or the half-plane, whichever is nearer: at least g / 2 = 0.125 m gained.
        assert left_y[-1] - left_y[0] >= 0.125


# --------------------------------------------------------------------------- the case


def test_case_is_picklable_validated_and_names_bad_fields():
    case = pr.make_push_case(recovery_steps=2, gait_phase=0.25, push_direction_xy=(3.0, 4.0))
    assert case.wall_y_m == pytest.approx(0.95, abs=1e-12)
    # Phase 0.25 from the left (wall-side) foot's first lift-off at 2.1 s: 2.1 + 0.55 s.
    assert case.push_start_s == pytest.approx(2.1 + 0.25 * 2.2, abs=1e-12)
    # Two left touchdowns after the push's end (2.75 s): 2.1 + 1.0 = 3.1 s and
    # 3.1 + 2.2 = 5.3 s, then 1.0 s: 5.3 + 1.0 - 2.75 = 3.55 s.
    assert case.settle_s == pytest.approx(3.55, abs=1e-12)
    assert case.push_direction_xy == pytest.approx((0.6, 0.8), abs=1e-15)
    assert pickle.loads(pickle.dumps(case)) == case
    sweep_case = make_case(case)  # JSON content for the runner
    assert pr.PushRecoveryCase.from_params(sweep_case.params) == case
    with pytest.raises(ConfigError, match="case.push_duration_s=nan"):
        pr.PushRecoveryCase(push_duration_s=float("nan")).validate()
    with pytest.raises(ConfigError, match="case.gait_phase=1.0"):
        pr.PushRecoveryCase(gait_phase=1.0).validate()
    with pytest.raises(ConfigError, match="case.plant='atlas'"):
        pr.PushRecoveryCase(plant="atlas").validate()
    with pytest.raises(ConfigError, match="force_max_n=10.0"):
        pr.PushRecoveryCase(force_min_n=20.0, force_max_n=10.0).validate()
    with pytest.raises(ConfigError, match="unknown"):
        pr.PushRecoveryCase.from_params({"plant": "lipm", "wall": 1.0})


# --------------------------------------------------------------------------- the bisection


def test_bisection_brackets_the_fall_on_the_reduced_closed_loop():
    case = pr.make_push_case(recovery_steps=1, hand_enabled=False, force_max_n=160.0,
                             force_tol_n=40.0, monotonic_grid_points=0, **SHORT)
    result = pr.max_impulse_worker(json.loads(make_case(case).params_json))
    survived = result["survived"]
    value, tol = survived["max_force_n"], case.force_tol_n
    assert not survived["censored"]
    assert 0.0 < value < case.force_max_n
    # 0 N and 160 N, then bisection halving 160 N down to <= 40 N: 2 steps.
    assert result["n_simulations"] == 2 + math.ceil(math.log2(160.0 / 40.0))
    assert survived["first_fall_force_n"] - value <= tol + 1e-12
    assert survived["max_impulse_ns"] == pytest.approx(value * 0.1, rel=1e-12)
    assert result["push_duration_s"] == 0.1
    # Re-simulated from scratch: the reported maximum survives, maximum + tol falls.
    assert not pr.simulate_push(case, value)["fell"]
    assert pr.simulate_push(case, value + tol)["fell"]


def test_humanoid_scenario_places_the_wall_and_push_of_the_case():
    from drake_handmpc.scenarios.scenario import load_scenario

    case = pr.make_push_case(plant="humanoid", recovery_steps=1, gait_phase=0.5,
                             push_direction_xy=(1.0, 1.0), hand_enabled=False, seed=7)
    scenario = pr.case_scenario(case, 120.0)
    shipped = load_scenario(scenario_name="default")
    normal = shipped.surfaces[0].rotation_WA()[:2, 0]  # outward, toward the robot
    # The surface lies 0.70 m from the origin on the wall's side: n . p_A = -0.70.
    assert float(normal @ scenario.surfaces[0].origin_W()[:2]) == pytest.approx(-0.70, abs=1e-12)
    # Footstep half-plane n . p >= -0.70 + 0.35: the feet stay 0.35 m from the surface.
    (plane,) = scenario.environment().no_step_half_planes()
    assert plane.offset_m == pytest.approx(-0.35, abs=1e-12)
    # Case direction (1, 1)/sqrt(2) (toward the wall and forward) -> x and -n in world.
    expected = (np.array([1.0, 0.0]) - normal) / math.sqrt(2.0)
    assert scenario.push.direction == pytest.approx(list(expected), abs=1e-12)
    assert scenario.push.force_n == 120.0 and scenario.push.start_s == pytest.approx(2.1)
    assert scenario.push.duration_s == 0.1 and not scenario.hand_enabled
    assert scenario.simulation.random_seed == 7
    # Phase 0.5 from the right (wall-side) foot's first lift-off at 1.0 s: 2.1 s, the
    # same foot state as the reduced model's phase 0.5 (4.3 s). The run holds the right
    # foot's touchdowns at 4.2 and 6.4 s after the push's end (2.2 s), then 1.0 s.
    assert case.wall_side == "right"
    assert scenario.simulation.duration_s == pytest.approx(6.4 + 1.0, abs=1e-12)
    too_short = pr.make_push_case(plant="humanoid", settle_s=0.5)
    with pytest.raises(ConfigError, match="settle_s=0.5"):
        pr.case_scenario(too_short, 0.0)


def test_humanoid_unpushed_run_stays_up():
    # Zero force: walking in place next to the 1-step wall for 2.1 s must not fall.
    case = pr.make_push_case(plant="humanoid", recovery_steps=1, gait_phase=0.0, settle_s=1.0)
    run = pr.simulate_push(case, 0.0)
    assert run["fell"] is False
    assert run["impulse_ns"] == 0.0 and run["contact_time_s"] is None


# --------------------------------------------------------------------------- aggregation


def _record(case: pr.PushRecoveryCase, impulse_ns: float | None,
            survived_ns: float | None = None) -> dict:
    """A record with ``impulse_ns`` recovered within limits and ``survived_ns`` (default the
    same) survived at all."""
    sweep_case = make_case(case)
    if impulse_ns is None:
        return {"case_id": sweep_case.case_id, "case": sweep_case.params, "status": "failed",
                "result": None, "error": {"type": "SweepError", "message": "boom"}}
    survived_ns = impulse_ns if survived_ns is None else survived_ns
    reason = "hand_force_limit" if case.hand_enabled else "capture_point"
    return push_record(case, impulse_ns, survived_ns, reason, fall_reason="body_contact")


def test_push_sweep_summary_on_hand_made_records():
    from drake_handmpc.experiments import push_sweep

    cases, records = [], []
    # k = 0: phases 0 and 0.5 with (without, with) = (4, 10) and (6, 12) N s.
    # k = 1: phase 0 (5, 5), phase 0.5 with-hand case failed.
    for k, phase, without, with_hand in ((0, 0.0, 4.0, 10.0), (0, 0.5, 6.0, 12.0),
                                         (1, 0.0, 5.0, 5.0), (1, 0.5, 5.0, None)):
        paper = 0.5 * without  # the paper-like baseline: half the strongest one
        for hand, polygon, impulse in ((False, "real", without), (False, "conservative", paper),
                                       (True, "conservative", with_hand)):
            case = pr.make_push_case(recovery_steps=k, gait_phase=phase, hand_enabled=hand,
                                     stage1_polygon=polygon, settle_s=3.0)
            cases.append(case)
            # With the hand the robot survives 2 N s more than it recovers within limits.
            records.append(_record(case, impulse, None if impulse is None or not hand
                                   else impulse + 2.0))
    summary = push_sweep.summarize(records, cases)
    by_k = {d["recovery_steps"]: d for d in summary["per_distance"]}
    # The paper-like baseline at k = 0: means 2.5 and 11 -> (11 - 2.5) / 2.5 = +340 %.
    assert by_k[0]["mean_max_impulse_without_hand_paper_ns"] == pytest.approx(2.5)
    assert by_k[0]["improvement_over_paper_baseline_of_means_percent"] == pytest.approx(340.0)
    # k = 0: means 5 and 11 -> (11 - 5) / 5 = +120 %; per phase +150 % and +100 %: mean +125 %.
    assert by_k[0]["improvement_of_means_percent"] == pytest.approx(120.0, abs=1e-9)
    assert by_k[0]["mean_improvement_percent"] == pytest.approx(125.0, abs=1e-9)
    assert by_k[0]["paper_improvement_percent"] == 233.0
    assert "target_improvement_percent" not in by_k[0]  # no internal aim in the results
    # Survived at all: with the hand 12 and 14 N s: means 5 and 13 -> +160 % beside it.
    assert by_k[0]["survived_mean_max_impulse_with_hand_ns"] == pytest.approx(13.0)
    assert by_k[0]["survived_improvement_of_means_percent"] == pytest.approx(160.0, abs=1e-9)
    assert by_k[0]["limit_reasons_with_hand"] == {"hand_force_limit": 2}
    assert by_k[0]["limit_reasons_without_hand"] == {"capture_point": 2}
    assert by_k[0]["fall_limit_reasons_with_hand"] == {"body_contact": 2}
    # k = 1: only phase 0 is complete: 0 %.
    assert by_k[1]["n_phases_complete"] == 1
    assert by_k[1]["improvement_of_means_percent"] == pytest.approx(0.0, abs=1e-12)
    assert summary["n_failed"] == 1 and "boom" in summary["failed"][0]["error"]
    failed_cell = [c for c in summary["cells"] if c["recovery_steps"] == 1
                   and c["gait_phase"] == 0.5][0]
    assert failed_cell["improvement_percent"] is None
    assert failed_cell["with_hand"]["status"] == "failed"


def test_survived_bracket_counts_the_within_limits_runs():
    """The survived bisection stops at 140 N under a fall at 160 N; the within-limits one,
    run after it on the same case, recovers 150 N within limits. A run within limits did
    not fall, so the cell's survived maximum is 150 N, from that run, and its first fall
    stays 160 N; where the survived bisection found the larger push, nothing moves."""
    from drake_handmpc.sweeps.push_tables import cell_side, survived_bracket

    case = pr.make_push_case(recovery_steps=1, gait_phase=0.2, settle_s=3.0)
    record = push_record(case, 15.0, 14.0, "hand_slip", fall_reason="body_contact")
    result = record["result"]
    result["survived"]["first_fall_force_n"] = 160.0
    result["within_limits"]["first_failure_force_n"] = 160.0
    result["within_limits"]["at_max"] = dict(result["within_limits"]["at_max"],
                                             contact_time_s=1.9)
    lifted = survived_bracket(result)
    assert lifted["max_force_n"] == 150.0 and lifted["max_impulse_ns"] == 15.0
    assert lifted["from_within_run"] is True
    assert lifted["at_max"]["contact_time_s"] == 1.9
    assert lifted["first_fall_force_n"] == 160.0
    side = cell_side(record)
    assert side["survived_max_impulse_ns"] == 15.0 and side["survived_max_force_n"] == 150.0
    assert side["survived_from_within_run"] is True and side["first_fall_force_n"] == 160.0
    assert side["max_impulse_ns"] == 15.0  # the within-limits bracket itself is unchanged
    assert result["survived"]["max_force_n"] == 140.0  # the record is not modified

    kept = push_record(case, 12.0, 18.0, "hand_slip")
    side = cell_side(kept)
    assert side["survived_max_impulse_ns"] == 18.0 and side["survived_from_within_run"] is False


# --------------------------------------------------------------------------- commands


def _check_cells_against_csv(document: dict, csv_path):
    with open(csv_path, newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == document["n_cases"]
    impulse = {(int(r["recovery_steps"]), float(r["push_angle_deg"]), float(r["gait_phase"]),
                r["hand_enabled"] == "True", r["stage1_polygon"]): float(r["max_impulse_ns"])
               for r in rows}
    for cell in document["cells"]:
        key = (cell["recovery_steps"], cell["push_angle_deg"], cell["gait_phase"])
        with_hand = impulse[key + (True, "conservative")]
        without = impulse[key + (False, "real")]
        if cell["without_hand_paper"] is not None:
            assert cell["without_hand_paper"]["max_impulse_ns"] == impulse[
                key + (False, "conservative")]
        assert cell["with_hand"]["max_impulse_ns"] == with_hand
        assert cell["without_hand"]["max_impulse_ns"] == without
        if without > 0.0:
            assert cell["improvement_percent"] == pytest.approx(
                100.0 * (with_hand - without) / without, rel=1e-12)
        else:
            assert cell["improvement_percent"] is None


def test_push_sweep_end_to_end_serial(tmp_path, capsys, monkeypatch):
    out = tmp_path / "push_sweep"
    # One distance, one phase: the hand and both baselines, 3 cases; 0 .. 100 N down to
    # 50 N with one grid push below the bracket: at most 4 runs each.
    argv = ["push-sweep", "--plant", "lipm", "--distances", "0", "--phases", "0",
            "--settle", "1.0", "--force-max", "100", "--force-tol", "50", "--grid-points", "1",
            "--executor", "serial", "--no-progress", "--out", str(out)]
    assert cli.main(argv) == 0
    for name in ("results.json", "push_sweep.csv", "push_sweep.png", "manifest.json",
                 "results.jsonl"):
        assert (out / name).stat().st_size > 0, name
    document = json.loads((out / "results.json").read_text())
    assert document["n_cases"] == 3 and document["n_failed"] == 0
    (cell,) = document["cells"]
    for side in ("with_hand", "without_hand", "without_hand_paper"):
        assert cell[side]["status"] == "ok" and cell[side]["n_simulations"] <= 4, side
        assert isinstance(cell[side]["steps_toward_wall"], int)
        assert isinstance(cell[side]["non_monotonic"], bool)
    (distance,) = document["per_distance"]
    assert distance["mean_max_impulse_without_hand_paper_ns"] == \
        cell["without_hand_paper"]["max_impulse_ns"]
    assert document["settings"]["push_duration_s"] == 0.1
    (cell,) = document["cells"]
    assert cell["wall_y_m"] == pytest.approx(0.45, abs=1e-12)
    for side in ("with_hand", "without_hand"):
        assert cell[side]["max_impulse_ns"] == pytest.approx(
            cell[side]["max_force_n"] * 0.1, rel=1e-12)
        # Both brackets and a reason for each; the within-limits maximum's run kept its
        # hand force within its candidate's limit.
        assert cell[side]["limit_reason"] in push_limits.LIMIT_REASONS
        assert cell[side]["fall_limit_reason"] in push_limits.LIMIT_REASONS
        assert cell[side]["survived_max_impulse_ns"] is not None
        ratio = cell[side]["at_max_hand_force_ratio"]
        assert ratio is None or ratio <= push_limits.HAND_FORCE_LIMIT_RATIO
        assert cell[side]["at_max_arm_surface_gap_m"] is None  # the reduced model: no arms
    (distance,) = document["per_distance"]
    assert distance["paper_improvement_percent"] == 233.0
    assert distance["improvement_of_means_percent"] == cell["improvement_percent"]
    _check_cells_against_csv(document, out / "push_sweep.csv")
    # Rerunning resumes: nothing is recomputed, the same document comes out.
    lines = (out / "results.jsonl").read_text().splitlines()
    assert cli.main(argv) == 0
    assert (out / "results.jsonl").read_text().splitlines() == lines
    again = json.loads((out / "results.json").read_text())
    assert again["cells"] == document["cells"]
    printed = capsys.readouterr().out
    assert "wrote" in printed and "gain = 100 (with - without) / without" in printed
    assert "target" not in printed  # only the paper's gains, explained in the header
    # A folder whose records have another layout is refused, not resumed into a mix.
    monkeypatch.setattr(pr, "RESULT_FORMAT", pr.RESULT_FORMAT + 1)
    assert cli.main(argv) == 2
    assert "holds a different sweep (scenario_fingerprint" in capsys.readouterr().err
    assert (out / "results.jsonl").read_text().splitlines() == lines


def test_push_map_end_to_end_serial(tmp_path):
    out = tmp_path / "push_map"
    # Two directions (toward and away from the wall) x one phase x one distance x
    # hand on/off = 4 cases; 0 .. 60 N with a 60 N tolerance: 2 runs each.
    argv = ["push-map", "--distances", "0", "--phases", "0", "--directions", "90", "270",
            "--settle", "1.0", "--force-max", "60", "--force-tol", "60", "--grid-points", "0",
            "--executor", "serial", "--no-progress", "--out", str(out)]
    assert cli.main(argv) == 0
    for name in ("results.json", "push_map.csv", "push_map_heatmaps.png",
                 "push_map_polar.png"):
        assert (out / name).stat().st_size > 0, name
    document = json.loads((out / "results.json").read_text())
    assert document["n_cases"] == 4 and document["n_failed"] == 0
    assert document["axes"] == {"recovery_steps": [0], "push_angle_deg": [90.0, 270.0],
                                "gait_phase": [0.0]}
    maps = document["maps"]
    for name in ("max_impulse_without_hand_ns", "max_impulse_with_hand_ns",
                 "improvement_percent"):
        assert np.shape(maps[name]) == (1, 2, 1)
    for cell in document["cells"]:
        j = document["axes"]["push_angle_deg"].index(cell["push_angle_deg"])
        assert maps["max_impulse_with_hand_ns"][0][j][0] == cell["with_hand"]["max_impulse_ns"]
        assert maps["improvement_percent"][0][j][0] == cell["improvement_percent"]
        assert cell["push_direction_xy"] == pytest.approx(
            [0.0, 1.0] if cell["push_angle_deg"] == 90.0 else [0.0, -1.0], abs=1e-15)
    _check_cells_against_csv(document, out / "push_map.csv")


# --------------------------------------------------------------------------- the protocol


def test_one_gait_phase_is_one_foot_state_on_both_plants():
    """The same phase gives the wall-side foot the same state (swinging or on the ground,
    and whether both feet are down) on the reduced model (wall left, left foot stands
    first) and the humanoid (wall right, right foot swings first)."""
    from drake_handmpc.core.config import MpcConfig
    from drake_handmpc.scenarios.scenario import load_scenario
    from drake_handmpc.walking.gait import GaitSchedule

    humanoid = load_scenario(scenario_name="default")
    plants = {"lipm": (GaitConfig(), MpcConfig()),
              "humanoid": (humanoid.gait, humanoid.mpc)}
    sides = {plant: pp.plant_wall_side(plant) for plant in plants}
    assert sides == {"lipm": "left", "humanoid": "right"}

    def wall_foot_state(plant, phase):
        gait, mpc = plants[plant]
        start = pp.push_start_for_phase(phase, sides[plant], gait)
        state = GaitSchedule.from_config(gait, mpc).state(start + 1e-6)
        swinging = not state["in_double_support"] and state["swing_side"] == sides[plant]
        return swinging, state["in_double_support"]

    phases = np.arange(0.0, 1.0, 0.025)
    states = {plant: [wall_foot_state(plant, phase) for phase in phases] for plant in plants}
    assert states["lipm"] == states["humanoid"]
    # The wall-side foot swings from phase 0 to its touchdown at 1.0 / 2.2 = 0.4545, both
    # feet stand until 0.5, then the far foot swings until 0.5 + 0.4545 = 0.9545.
    touchdown = 1.0 / 2.2 - 1e-9
    expected = [(bool(phase < touchdown),
                 bool(touchdown <= phase < 0.5 or phase >= 0.5 + touchdown))
                for phase in phases]
    assert states["lipm"] == expected
    # And the reduced plant's logged feet agree: at phase 0.2 the left foot is in the air.
    case = pr.make_push_case(recovery_steps=1, gait_phase=0.2, hand_enabled=False, settle_s=0.2)
    run = pr.simulate_push(case, 0.0)
    assert run["fell"] is False and case.push_start_s == pytest.approx(2.1 + 0.44)


def test_protocol_window_holds_two_wall_side_steps_after_every_push():
    for plant in ("lipm", "humanoid"):
        side = pp.plant_wall_side(plant)
        for phase in (0.0, 0.2, 0.4, 0.6, 0.8):
            case = pr.make_push_case(plant=plant, recovery_steps=1, gait_phase=phase)
            end = case.push_start_s + case.push_duration_s
            touchdowns = gait_touchdowns(side, case.duration_s)
            after = [t for t in touchdowns if end < t <= case.duration_s - 1.0 + 1e-9]
            assert len(after) == 2, (plant, phase, after)


def gait_touchdowns(side, until_s):
    """Independent: the side's touchdowns from the gait's timing by enumeration."""
    gait = GaitConfig()
    step = gait.single_support_s + gait.double_support_s
    times, t, stance = [], gait.initial_double_support_s, gait.first_stance_side
    while t < until_s:
        swing = "right" if stance == "left" else "left"
        if swing == side:
            times.append(t + gait.single_support_s)
        t += step
        stance = swing
    return times


def test_monotonic_check_finds_a_harder_push_that_was_recovered(monkeypatch):
    """A constructed survival: falls at [20, 30) N and from 70 N on. Bisection on 0..100 N
    alone finds the 70 N edge; the grid below it hits the failing band and the bracket
    moves there."""
    def fake(case, force):
        fell = 20.0 <= force < 30.0 or force >= 70.0
        # Within limits exactly when it survived: the two brackets must agree.
        return {"fell": fell, "force_n": force, "impulse_ns": 0.1 * force,
                "steps_toward_wall": 0, "footsteps": [], "sim_time_s": 1.0,
                "within_limits": not fell, "limit_reason": "pelvis_drop" if fell else "none"}

    monkeypatch.setattr(pr, "simulate_push", fake)
    case = pr.make_push_case(recovery_steps=0, force_max_n=100.0, force_tol_n=2.0,
                             monotonic_grid_points=3, settle_s=1.0)
    result = pr.find_max_impulse(case)["survived"]
    # Bisection: 0, 100, 50, 75, 62.5, 68.75, 71.875, 70.3125 (bracket width 1.56 <= 2):
    # F* = 68.75 N; the grid at 68.75 (1/4, 2/4, 3/4) = 17.2, 34.4, 51.6 N all survive, so
    # the band [20, 30) is missed and the cell looks monotonic.
    assert not result["non_monotonic"]
    assert result["max_force_n"] == pytest.approx(68.75)
    case = pr.make_push_case(recovery_steps=0, force_max_n=100.0, force_tol_n=2.0,
                             monotonic_grid_points=5, settle_s=1.0)
    full = pr.find_max_impulse(case)
    result = full["survived"]
    # Grid at 68.75 k / 6: 11.46, 22.92 (falls), 34.38, 45.83, 57.29 N: non-monotonic; the
    # bracket [11.46, 22.92] is bisected to 2 N: 17.19 survives, 20.05 falls, 18.62
    # survives (width 1.43): F* = 18.62 N, within 2 N below the band's 20 N edge.
    assert result["non_monotonic"]
    assert result["max_force_n"] == pytest.approx(68.75 * 13.0 / 48.0)  # lo + 5/8 (hi - lo)
    assert result["first_fall_force_n"] - result["max_force_n"] <= 2.0 + 1e-9
    assert [g["survived"] for g in result["grid"]] == [True, False, True, True, True]
    assert not result["censored"]
    within = full["within_limits"]
    assert within["non_monotonic"] and within["max_force_n"] == result["max_force_n"]


def test_push_sweep_on_the_humanoid_end_to_end(tmp_path):
    """One phase, one distance, the hand case alone, two pushes (0 and 60 N): the
    humanoid protocol runs through the sweep and records its stepping."""
    out = tmp_path / "humanoid_sweep"
    argv = ["push-sweep", "--plant", "humanoid", "--distances", "1", "--phases", "0",
            "--settle", "1.0", "--force-max", "60", "--force-tol", "60", "--grid-points", "0",
            "--baselines", "none", "--executor", "serial", "--no-progress", "--out", str(out)]
    assert cli.main(argv) == 0
    document = json.loads((out / "results.json").read_text())
    assert document["n_cases"] == 1 and document["n_failed"] == 0
    (cell,) = document["cells"]
    assert cell["push_start_s"] == pytest.approx(1.0)  # the right foot's first lift-off
    side = cell["with_hand"]
    assert side["status"] == "ok" and side["n_simulations"] == 2
    assert isinstance(side["steps_toward_wall"], int)
    assert isinstance(side["footsteps"], list)
    # The humanoid's arm clearance at the largest push within limits: measured, not inside.
    assert side["at_max_arm_surface_gap_m"] >= push_limits.ARM_SURFACE_GAP_MIN_M


def test_out_of_reach_polygon_lets_the_reduced_model_step_at_a_wall_out_of_reach():
    """The reduced model at the 2-step wall (0.95 m), phase 0.4, 150 N: with the hand on
    the conservative polygon it falls (the hand late); with ``mpc.out_of_reach_polygon_scale``
    0.9 the hand is out of reach from the start, Stage 1 plans on the foot scaled by 0.9
    (every plan before the hand is called, counted in the summary and flagged on the
    plans), and it recovers. Off, no plan is flagged."""
    from drake_handmpc.running.closed_loop import run_closed_loop

    case = pr.make_push_case(recovery_steps=2, gait_phase=0.4)
    summaries = {}
    for scale in (0.0, 0.9):
        scenario = pr.case_scenario(case, 150.0)
        scenario.mpc.out_of_reach_polygon_scale = scale
        result = run_closed_loop(scenario.validate())
        summaries[scale] = result["summary"]
        flagged = np.asarray(result["log"].plan_out_of_reach)
        assert summaries[scale]["mpc_out_of_reach_plans"] == int(flagged.sum())
        for plan in result["log"].plans:
            width = plan.zmp_upper[0, 1] - plan.zmp_lower[0, 1]
            single = not plan.in_double_support
            if single and plan.out_of_reach_polygon:
                assert width == pytest.approx(0.9 * scenario.robot.foot_width_m)
            elif single:
                assert width == pytest.approx(scenario.mpc.support_polygon_scale
                                              * scenario.robot.foot_width_m)
    assert summaries[0.0]["fell"] and summaries[0.0]["mpc_out_of_reach_plans"] == 0
    assert not summaries[0.9]["fell"] and summaries[0.9]["recovered_within_limits"]
    assert summaries[0.9]["mpc_out_of_reach_plans"] >= 40
