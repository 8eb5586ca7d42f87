"""Closed loop: WalkingMpcSystem on LipmPlant (the issue's "Must show"), the system, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_handmpc.cli import main
from drake_handmpc.core.config import GaitConfig, MpcConfig, PushConfig
from drake_handmpc.experiments.lipm_walk import run_lipm_walk
from drake_handmpc.walking.plan import NoStepHalfPlane
from drake_handmpc.walking.system import WalkingMpcSystem

# See tests/test_walking_mpc.py: the quadratic slack penalty leaves ~1e-6 m
# where a ZMP bound is active; real need for slack is millimetres or more.
ZERO_SLACK_M = 1e-5
# A moderate push: 100 N for 0.1 s (10 N s, 0.16 m/s on 62.5 kg), 0.7 s into
# the single support that ends at 3.1 s (stance: right foot).
MODERATE = {"force_n": 100.0, "start_s": 2.7, "duration_s": 0.1}


def push(direction, **overrides):
    return PushConfig(direction=list(direction), **{**MODERATE, **overrides})


@pytest.fixture(scope="module")
def in_place():
    return run_lipm_walk(duration_s=10.0)


def test_walking_in_place_10_s(in_place):
    summary, log = in_place["summary"], in_place["log"]
    assert not summary["fell"]
    assert summary["mpc_failures"] == 0
    assert summary["max_slack_m"] < ZERO_SLACK_M
    # Issue: the plant's ZMP stays inside the conservative polygon to 1 mm.
    assert summary["max_zmp_violation_m"] < 1e-3
    assert summary["footsteps_landed"] == 8  # touchdowns at 2.0, 3.1, ..., 9.7 s
    # It really steps: the ZMP visits both feet (+-0.1 m nominal).
    assert log["zmp"][:, 1].max() > 0.08 and log["zmp"][:, 1].min() < -0.06
    assert np.all(np.isfinite(log["com_state"]))


def test_walking_at_0_2_m_per_s():
    result = run_lipm_walk(duration_s=12.0, velocity_xy=(0.2, 0.0))
    log = result["log"]
    assert not result["summary"]["fell"]
    assert result["summary"]["max_slack_m"] < ZERO_SLACK_M
    # After the first two steps (touchdowns at 2.0 and 3.1 s); the log is
    # uniform in time, so the sample mean is the time average.
    after = log["times_s"] >= 3.1
    mean_velocity = log["com_state"][after, 3:5].mean(axis=0)
    assert abs(mean_velocity[0] - 0.2) < 0.02
    assert abs(mean_velocity[1]) < 0.02


@pytest.mark.parametrize("direction, axis", [((1.0, 0.0), 0), ((0.0, 1.0), 1)],
                         ids=["forward", "lateral"])
def test_moderate_push_recovered_by_stepping_alone(in_place, direction, axis):
    result = run_lipm_walk(duration_s=8.0, push=push(direction))
    summary, log = result["summary"], result["log"]
    assert not summary["fell"]
    assert summary["max_slack_m"] < ZERO_SLACK_M
    assert summary["mpc_failures"] == 0
    # Footstep adaptation: the step after the push lands >= 2 cm from where
    # the unpushed walk put it (same touchdown at 3.1 s).
    reference = in_place["log"]["footsteps"]
    pushed = log["footsteps"]
    assert pushed[1, 0] == pytest.approx(3.1) and reference[1, 0] == pytest.approx(3.1)
    assert abs(pushed[1, 1 + axis] - reference[1, 1 + axis]) > 0.02
    # The push itself drives the plant's CoP out of the conservative box (the
    # real foot takes it): the violation metric sees it, > 3 cm (the real foot
    # reaches 0.054 m beyond the conservative box laterally, 0.099 m forward).
    assert summary["max_zmp_violation_m"] > 0.03
    # And the walk settles: the push-direction velocity averages ~0 over the last 2 s.
    late = log["times_s"] >= 6.0
    assert abs(log["com_state"][late, 3 + axis].mean()) < 0.05


def test_push_toward_a_no_step_half_plane_needs_slack_only_after_n_d():
    wall = NoStepHalfPlane(normal_xy=(-1.0, 0.0), offset_m=-0.15)  # footsteps at x <= 0.15 m
    strong = push((1.0, 0.0), force_n=200.0)
    delay = 4
    free = run_lipm_walk(duration_s=6.0, push=strong, reach_delay_steps=delay)
    # Without the wall, stepping absorbs the push: zero slack.
    assert free["summary"]["max_slack_m"] < ZERO_SLACK_M
    assert free["log"]["footsteps"][1, 1] > 0.15
    blocked = run_lipm_walk(duration_s=6.0, push=strong, reach_delay_steps=delay,
                            no_step_half_planes=[wall])
    slack = blocked["log"]["plan_slack"]  # (ticks, N, 2)
    assert blocked["summary"]["max_slack_m"] > 1e-2
    assert np.all(slack[:, :delay] == 0.0)
    needing = np.abs(slack).max(axis=2) > 1e-4
    first_tick = int(np.argmax(needing.any(axis=1)))
    assert blocked["log"]["plan_times_s"][first_tick] >= 2.7 - 1e-9  # not before the push
    assert int(np.argmax(needing[first_tick])) == delay  # starts exactly at step N_D
    assert np.all(blocked["log"]["footsteps"][:, 1] <= 0.15 + 1e-6)


def test_mirrored_lateral_push_mirrors_the_walk():
    left = run_lipm_walk(duration_s=5.0, push=push((0.0, 1.0)),
                         gait=GaitConfig(first_stance_side="left"))["log"]
    right = run_lipm_walk(duration_s=5.0, push=push((0.0, -1.0)),
                          gait=GaitConfig(first_stance_side="right"))["log"]
    # Mirror symmetric to integration and solver rounding: 1e-6 m.
    np.testing.assert_allclose(right["com_state"][:, 0], left["com_state"][:, 0], atol=1e-6)
    np.testing.assert_allclose(right["com_state"][:, 1], -left["com_state"][:, 1], atol=1e-6)
    np.testing.assert_allclose(right["zmp"] * [1, -1], left["zmp"], atol=1e-6)
    np.testing.assert_allclose(right["footsteps"][:, 1:] * [1, -1], left["footsteps"][:, 1:],
                               atol=1e-6)


def test_same_inputs_same_log():
    a = run_lipm_walk(duration_s=3.0, push=push((1.0, 0.0)))["log"]
    b = run_lipm_walk(duration_s=3.0, push=push((1.0, 0.0)))["log"]
    for name in ("com_state", "zmp", "foot_state", "plan_slack"):
        np.testing.assert_array_equal(a[name], b[name])


# ------------------------------------------------------------------- system
def test_system_counts_failed_solves_and_never_emits_nan():
    system = WalkingMpcSystem.from_config(mpc=MpcConfig(max_solver_iterations=1))
    context = system.CreateDefaultContext()
    system.get_com_state_input_port().FixValue(context, np.zeros(6))
    system.get_reach_delay_steps_input_port().FixValue(context, [4.0])
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.35)  # updates at 0.0, 0.1, 0.2, 0.3
    assert system.solve_count(context) == 4
    assert system.failure_count(context) == 4
    assert np.all(np.isfinite(system.get_com_desired_output_port().Eval(context)))
    plan = system.get_walking_plan_output_port().Eval(context)
    assert plan.failed and "daqp exitflag" in plan.status


def test_system_treats_non_finite_inputs_as_failures_and_clips_n_d():
    system = WalkingMpcSystem.from_config()
    context = system.CreateDefaultContext()
    system.get_com_state_input_port().FixValue(context, np.zeros(6))
    system.get_reach_delay_steps_input_port().FixValue(context, [99.0])
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.05)
    assert system.failure_count(context) == 0
    assert system.current_plan(context).reach_delay_steps == 16  # clipped to N (no hand)
    system.get_reach_delay_steps_input_port().FixValue(context, [-3.4])
    simulator.AdvanceTo(0.15)
    assert system.current_plan(context).reach_delay_steps == 0
    system.get_com_state_input_port().FixValue(context, [np.nan, 0, 0.78, 0, 0, 0])
    simulator.AdvanceTo(0.25)
    assert system.failure_count(context) == 1
    assert "non-finite com_state" in system.current_plan(context).status
    assert np.all(np.isfinite(system.get_com_desired_output_port().Eval(context)))
    slack = system.get_zmp_slack_output_port().Eval(context)
    assert slack.shape == (16, 2) and np.all(np.isfinite(slack))


def test_footstep_plan_output_follows_the_gait_clock():
    system = WalkingMpcSystem.from_config()
    context = system.CreateDefaultContext()
    system.get_com_state_input_port().FixValue(context, np.zeros(6))
    system.get_reach_delay_steps_input_port().FixValue(context, [4.0])
    simulator = Simulator(system, context)
    simulator.AdvanceTo(1.55)
    plan = system.get_footstep_plan_output_port().Eval(context)
    assert plan.stance_side == "left" and not plan.in_double_support
    assert plan.next_footstep is not None and plan.next_footstep.side == "right"
    assert plan.next_footstep.touchdown_time_s == pytest.approx(2.0)
    # Cycle 0 runs 0.9 .. 2.0 s (the last 0.1 s of the initial double support + 1.0 s).
    assert plan.gait_phase == pytest.approx((1.55 - 0.9) / 1.1)
    desired = system.get_com_desired_output_port().Eval(context)
    expected = system.current_plan(context).com_state_at(1.55).reshape(-1)
    np.testing.assert_allclose(desired, expected, atol=1e-12)


# ---------------------------------------------------------------------- CLI
def test_lipm_walk_cli_writes_its_outputs(tmp_path, capsys):
    out = tmp_path / "walk"
    code = main(["lipm-walk", "--duration", "2.5", "--push-force", "50", "--push-start", "1.5",
                 "--push-direction", "1", "0", "--wall", "-1", "0", "-0.3", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("fell", "max_zmp_violation_m", "max_slack_m", "mpc_failures",
                "mpc_solve_ms_median"):
        assert key in summary
    assert (out / "lipm_walk.png").stat().st_size > 10_000
    with np.load(out / "log.npz") as log:
        assert log["com_state"].shape[1] == 6
    assert "max_slack_m" in capsys.readouterr().out


def test_bench_mpc_cli_writes_results(tmp_path):
    out = tmp_path / "bench"
    assert main(["bench-mpc", "--duration", "2", "--repeats", "1", "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["daqp"]["failures"] == 0 and results["osqp"]["failures"] == 0
    assert results["max_footstep_difference_m"] < 1e-5
    assert results["daqp"]["median_ms"] > 0.0 and results["osqp"]["p90_ms"] > 0.0


def test_a_walk_whose_mpc_solves_all_fail_says_so():
    """A solver allowed one iteration (walking at 0.25 m/s): every MPC solve fails, each
    tick falls back, and the summary's warnings say so (before, a run whose solves all
    failed exited 0 with no word of it). 1 s at the 0.1 s MPC period: 11 solves."""
    from drake_handmpc.core.config import MpcConfig
    from drake_handmpc.experiments.lipm_walk import run_lipm_walk, solve_warnings

    summary = run_lipm_walk(duration_s=1.0, velocity_xy=(0.25, 0.0),
                            mpc=MpcConfig(max_solver_iterations=1))["summary"]
    assert summary["mpc_solves"] > 0
    assert summary["mpc_failures"] == summary["mpc_solves"]
    assert summary["warnings"] == solve_warnings(summary["mpc_solves"], summary["mpc_solves"])
    assert summary["warnings"][0].startswith(f"every one of the {summary['mpc_solves']} MPC")
    assert solve_warnings(0, 11) == []
    assert solve_warnings(2, 11) == ["2 of 11 MPC solves failed (each re-used the previous plan)"]


def test_lipm_walk_runs_through_simulate_with_the_shipped_scenario(monkeypatch):
    """``lipm-walk`` runs the one run path: its arrays are the SimulationLog's that
    ``simulate`` returned for the shipped ``lipm_walk`` scenario, and N_D is that
    scenario's ``walk_reach_delay_steps`` (4)."""
    from drake_handmpc.running import simulation
    from drake_handmpc.running.run_log import SimulationLog

    seen = []
    real = simulation.simulate

    def spy(scenario, progress=False):
        seen.append(scenario)
        return real(scenario, progress=progress)

    monkeypatch.setattr(simulation, "simulate", spy)
    result = run_lipm_walk(duration_s=1.0)
    assert [s.name for s in seen] == ["lipm_walk"] and seen[0].walk_reach_delay_steps == 4
    run = result["simulation_log"]
    assert isinstance(run, SimulationLog) and result["log"]["com_state"] is run.com
    assert result["summary"]["reach_delay_steps"] == 4
    assert all(plan.reach_delay_steps == 4 for plan in result["plans"])
