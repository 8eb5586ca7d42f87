"""qp-compare: its vectorized sweep against daqp and the per-candidate solver, and its outputs."""

import argparse
import json

import daqp
import numpy as np
import pytest

from drake_handmpc.contact_force import (
    FOOT_LOAD_MARGIN,
    force_line,
    qp2_step_matrices,
    solve_contact_force,
    vertical_force_bounds,
)
from drake_handmpc.contacts import ContactCandidate
from drake_handmpc.experiments import qp_compare
from drake_handmpc.lipm import GRAVITY

SETTINGS = qp_compare.SweepSettings(outer_samples=4)


def test_sampling_is_per_outer_sample_reproducible_and_proper():
    whole = qp_compare.sample_cases(SETTINGS, 0, 4)
    tail = qp_compare.sample_cases(SETTINGS, 2, 4)
    assert whole["rotations"].shape == (4 * qp_compare.INNER, 3, 3)
    for key in ("rotations", "mu", "delta", "cdd", "outer"):
        np.testing.assert_array_equal(whole[key][2 * qp_compare.INNER:], tail[key])
    R = whole["rotations"]
    np.testing.assert_allclose(np.einsum("nji,njk->nik", R, R), np.broadcast_to(np.eye(3),
                               R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # The inner grid: 4 mu x 10 x 10 Delta Z, each outer sample crossed with all of it.
    assert set(np.round(whole["mu"], 12)) == set(qp_compare.MU_GRID)
    assert np.all(np.abs(whole["delta"]) <= 0.05 + 1e-15)
    assert len(np.unique(whole["delta"][:qp_compare.INNER], axis=0)) == 100


def test_qp2_sweep_matches_daqp_on_the_literal_mccormick_qp():
    chunk = qp_compare.sample_cases(SETTINGS, 0, 2)
    results = qp_compare.evaluate_cases(chunk, SETTINGS)
    rng = np.random.default_rng(0)
    cap = (1.0 - FOOT_LOAD_MARGIN) * SETTINGS.mass * GRAVITY
    p = np.asarray(SETTINGS.contact_point)
    com = np.array([[0.0, 0.0, SETTINGS.com_height]])
    checked_feasible = 0
    for index in rng.choice(len(chunk["mu"]), 300, replace=False):
        R, mu = chunk["rotations"][index], float(chunk["mu"][index])
        a, o = force_line(p[None], chunk["delta"][index][None], com, chunk["cdd"][index][None],
                          SETTINGS.mass)
        lo, hi = vertical_force_bounds(R[None], np.array([mu]),
                                       np.array([SETTINGS.max_normal_force]), cap)
        qp = qp2_step_matrices(R, mu, SETTINGS.max_normal_force, a[0, 0], o[0, 0], p[2],
                               SETTINGS.mass, SETTINGS.kappa, SETTINGS.slack_bound,
                               float(lo[0]), float(hi[0]))
        x, _, exitflag, _ = daqp.solve(qp["H"], qp["f"], qp["A"], qp["bupper"], qp["blower"],
                                       primal_tol=1e-10)
        assert (exitflag >= 1) == bool(results["qp2_feasible"][index])
        if exitflag >= 1:
            force = qp["M"] @ x + qp["e"]
            surface = force @ R
            cost = surface[0] ** 2 + surface[1] ** 2 + SETTINGS.kappa * surface[2] ** 2
            # Two exact solvers of one strictly convex (in force) QP: daqp's 1e-10 tolerances.
            assert cost == pytest.approx(results["qp2_cost"][index], rel=1e-6, abs=1e-7)
            checked_feasible += 1
    assert checked_feasible >= 100


def test_qp1_sweep_matches_the_per_candidate_solver():
    chunk = qp_compare.sample_cases(SETTINGS, 0, 1)
    results = qp_compare.evaluate_cases(chunk, SETTINGS)
    com = np.array([[0.0, 0.0, SETTINGS.com_height]])
    for index in range(0, qp_compare.INNER, 7):
        candidate = ContactCandidate(SETTINGS.contact_point, chunk["rotations"][index],
                                     chunk["mu"][index], SETTINGS.max_normal_force)
        single = solve_contact_force(candidate, chunk["delta"][index][None], com,
                                     chunk["cdd"][index][None], mass=SETTINGS.mass,
                                     kappa=SETTINGS.kappa)
        assert single.feasible[0] == results["qp1_feasible"][index]
        np.testing.assert_allclose(single.forces[0], results["qp1_forces"][index], atol=1e-9)


def test_qp2_succeeds_wherever_qp1_does_at_no_more_force_cost():
    chunk = qp_compare.sample_cases(SETTINGS, 0, 4)
    results = qp_compare.evaluate_cases(chunk, SETTINGS)
    assert np.all(results["qp2_feasible"][results["qp1_feasible"]])
    both = results["qp1_feasible"]
    assert np.all(results["qp2_cost"][both] <= results["qp1_cost"][both] * (1 + 1e-9) + 1e-9)
    assert results["qp2_feasible"].sum() > results["qp1_feasible"].sum()


def test_chunked_summaries_merge_to_the_whole():
    settings = {"outer_samples": 4, "relaxation_checks_per_chunk": 3}
    parts = [qp_compare.chunk_worker({"first_outer": f, "stop_outer": s, "settings": settings})
             for f, s in ((0, 1), (1, 4))]
    merged = qp_compare.merge(parts)
    chunk = qp_compare.sample_cases(SETTINGS, 0, 4)
    whole = qp_compare.summarize(chunk, qp_compare.evaluate_cases(chunk, SETTINGS))
    for key in ("cases", "qp1_success", "qp2_success"):
        assert merged[key] == whole[key]
    for key in ("qp1_force_sum", "qp2_force_sum"):
        np.testing.assert_allclose(merged[key], whole[key], rtol=1e-12)
    assert merged["daqp_checked"] == 6 and merged["daqp_disagreements"] == 0
    assert merged["daqp_cost_gap"] <= 1e-6
    json.dumps(merged)  # runner workers must return JSON


def test_cli_quick_run_writes_results(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    qp_compare.add_arguments(parser)
    args = parser.parse_args(["--out", str(tmp_path), "--cases", "800", "--chunk-outer", "1",
                              "--executor", "serial", "--no-progress"])
    assert qp_compare.run(args) == 0
    record = json.loads((tmp_path / "results.json").read_text())
    assert record["results"]["cases"] == 800
    assert "Haar" in record["sampling"] and record["paper"]["qp2_success_rate"] == 0.736
    for name in ("qp1_success_rate", "qp2_success_rate"):
        assert 0.0 <= record["results"][name] <= 1.0
    assert (tmp_path / "per_mu.csv").read_text().count("\n") == 1 + len(qp_compare.MU_GRID)
    assert (tmp_path / "fig6_feasible_sets.png").stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "sampling:" in printed and "36.1%" in printed


def test_cli_goes_through_the_sweep_runner_and_resumes(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    qp_compare.add_arguments(parser)
    argv = ["--out", str(tmp_path), "--cases", "1200", "--chunk-outer", "1",
            "--executor", "serial", "--no-progress"]
    assert qp_compare.run(parser.parse_args(argv)) == 0
    first = json.loads((tmp_path / "results.json").read_text())["results"]
    chunk_log = (tmp_path / "chunks" / "results.jsonl").read_text().splitlines()
    assert len(chunk_log) == 3  # 1200 cases = 3 chunks of 400
    # A rerun resumes: nothing recomputed, the same statistics.
    assert qp_compare.run(parser.parse_args(argv)) == 0
    assert (tmp_path / "chunks" / "results.jsonl").read_text().splitlines() == chunk_log
    assert json.loads((tmp_path / "results.json").read_text())["results"] == first
    # A different grid in the same folder is refused without --restart.
    changed = argv[:3] + ["1600"] + argv[4:]
    assert qp_compare.run(parser.parse_args(changed)) == 2
    assert qp_compare.run(parser.parse_args(changed + ["--restart"])) == 0
