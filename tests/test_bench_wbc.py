"""bench-wbc on a tiny case: the timing record, the standalone plant replay, the CLI output.

Speeds are never asserted (they belong to the benchmark's printout); these tests check
that what the benchmark reports is consistent and complete.
"""

import argparse
import json

import numpy as np
import pytest

from drake_handmpc.experiments import bench_wbc


@pytest.fixture(scope="module")
def stand_record():
    return bench_wbc.run_closed_loop("stand", 0.1, progress=False)


def test_record_budget_is_the_step_split(stand_record):
    record = stand_record
    assert not record["fell"] and record["error"] == ""
    assert record["qp_failures"] == 0
    timings = record["_timings_s"]
    # One tick per 1 ms controller period over 0.1 s (the tick at t = 0 included).
    assert 100 <= timings.shape[0] <= 101
    budget = record["step_budget_ms"]
    steps = round(record["sim_time_s"] / record["time_step_s"])
    # The split is an identity of the measured wall times (1e-9 ms: float round-off).
    assert budget["step_mean"] == pytest.approx(record["wall_time_s"] / steps * 1e3, abs=1e-9)
    assert budget["tick_mean"] == pytest.approx(timings[:, 4].mean() * 1e3, abs=1e-9)
    assert budget["rest_mean"] == pytest.approx(
        budget["step_mean"] - budget["tick_mean"], abs=1e-9)
    # The parts of a tick fit inside it (each part is timed inside the whole).
    assert np.all(timings[:, :4].sum(axis=1) <= timings[:, 4] + 1e-12)


def test_plant_replay_times_the_requested_steps(stand_record):
    result = bench_wbc.plant_step_replay(stand_record, max_steps=60, window_s=0.02)
    assert result["count"] == 60  # three 20-step windows
    assert result["median_ms"] > 0.0 and np.isfinite(result["p90_ms"])


def test_plant_replay_without_usable_windows_reports_nothing(stand_record):
    # A window longer than the logged run cannot start anywhere.
    result = bench_wbc.plant_step_replay(stand_record, max_steps=10, window_s=1.0)
    assert result["count"] == 0 and result["median_ms"] is None


def test_cli_writes_targets_for_each_solver(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    bench_wbc.add_arguments(parser)
    args = parser.parse_args(["--out", str(tmp_path), "--scenarios", "stand", "--duration",
                              "0.05", "--runs", "1", "--replay-ticks", "20"])
    assert bench_wbc.run(args) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    groups = [(group["discrete_contact_approximation"], group["dynamics"])
              for group in results["groups"]]
    # Both dynamics side by side for each solver (the default --dynamics).
    assert groups == [("sap", "drake"), ("sap", "pinocchio"), ("tamsi", "drake"),
                      ("tamsi", "pinocchio")]
    for group in results["groups"]:
        assert set(group["step_budget_ms"]) == {"step_mean", "tick_mean", "rest_mean"}
        assert group["plant_step_standalone"]["count"] > 0
        assert group["replay"]["total"]["count"] == 20
        split = group["rest_split_ms"]
        # The split is an identity: its parts add up to the rest (1e-9 ms: round-off).
        assert sum(split.values()) == pytest.approx(group["step_budget_ms"]["rest_mean"],
                                                    abs=1e-9)
        assert group["plant_limit_fraction"] == pytest.approx(
            split["plant"] / group["step_budget_ms"]["step_mean"], rel=1e-12)
        cpu = group["cpu_split_ms"]
        parts = ("plant", "hand_force_sensor", "python_update_dispatch",
                 "controller_and_other")
        assert sum(cpu[part] for part in parts) == pytest.approx(cpu["loop_step"], abs=1e-9)
    assert (tmp_path / "tick_times.png").stat().st_size > 0
    printed = capsys.readouterr().out
    assert "plant step alone" in printed and "targets [" not in printed  # no walk_in_place
    assert printed.count("side by side stand") == 2  # pinocchio / drake, per solver


def test_plant_replay_with_extras_adds_the_named_systems(stand_record):
    for extras in (("hand_force_sensor",), ("python_update",)):
        result = bench_wbc.plant_step_replay(stand_record, max_steps=20, window_s=0.02,
                                             extras=extras)
        assert result["count"] == 20
    with pytest.raises(ValueError, match="extras"):
        bench_wbc.plant_step_replay(stand_record, max_steps=20, extras=("logger",))
