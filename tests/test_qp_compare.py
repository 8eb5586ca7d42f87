"""qp-compare: its vectorized sweep against daqp and the per-candidate solver, and its outputs."""

import argparse
import json

import daqp
import newton_euler  # tests/newton_euler.py
import numpy as np
import pytest

from drake_handmpc.contact_force import (
    FOOT_LOAD_MARGIN,
    force_line,
    qp2_step_matrices,
    vertical_force_bounds,
)
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.experiments import qp_compare

SETTINGS = qp_compare.SweepSettings(outer_samples=4)
COM = (0.0, 0.0, SETTINGS.com_height)  # m, every case's CoM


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
            cost = newton_euler.force_cost(force, R, SETTINGS.kappa)
            # Two exact solvers of one strictly convex (in force) QP: daqp's 1e-10 tolerances.
            assert cost == pytest.approx(results["qp2_cost"][index], rel=1e-6, abs=1e-7)
            checked_feasible += 1
    assert checked_feasible >= 100


def test_qp1_sweep_against_brute_force_on_the_newton_euler_line():
    """The sweep's QP1 (closed form, vectorized) against a dense search written here on the
    line of forces whose moment balance about the ground puts the ZMP at Z_lipm + Delta Z.

    Fails if the sweep's force misses that ZMP (a wrong sign in eq. 8's line), leaves the
    pyramid, is not the cheapest (a wrong clamp), or if feasibility is misjudged."""
    chunk = qp_compare.sample_cases(SETTINGS, 0, 1)
    results = qp_compare.evaluate_cases(chunk, SETTINGS)
    cap = (1.0 - FOOT_LOAD_MARGIN) * SETTINGS.mass * GRAVITY
    compared = feasible_by_search = 0
    for index in range(0, qp_compare.INNER, 7):
        R, mu = chunk["rotations"][index], float(chunk["mu"][index])
        delta, cdd = chunk["delta"][index], chunk["cdd"][index]
        cost, _ = newton_euler.brute_force_qp1(
            SETTINGS.mass, COM, cdd, SETTINGS.contact_point, delta, R, mu,
            SETTINGS.max_normal_force, SETTINGS.kappa, cap)
        if np.isfinite(cost):
            feasible_by_search += 1
            assert results["qp1_feasible"][index], index
        if not results["qp1_feasible"][index]:
            continue
        force = results["qp1_forces"][index]
        target, rows, constants = newton_euler.zmp_moment_rows(
            SETTINGS.mass, COM, cdd, SETTINGS.contact_point, delta)
        weight = SETTINGS.mass * GRAVITY
        # On the line (moments of O(100 N m)), in the pyramid, at the cap.
        np.testing.assert_allclose(rows @ force + constants, target * (weight - force[2]),
                                   atol=1e-8)
        A_cone, b_cone = newton_euler.pyramid_rows(R, mu, SETTINGS.max_normal_force)
        assert np.all(A_cone @ force <= b_cone + 1e-6) and force[2] <= cap + 1e-9
        if np.isfinite(cost):
            # A grid of ~0.05 N zoomed twice by 200: the search ends within ~1e-6 N of
            # the optimum (or of the feasible end it sits at), its cost never below it.
            assert results["qp1_cost"][index] <= cost + 1e-9 * (1 + cost)
            assert results["qp1_cost"][index] == pytest.approx(cost, rel=1e-7, abs=1e-6)
            compared += 1
    assert compared >= 10 and feasible_by_search >= 10


def _feasible_by_lp(settings, R, mu, delta, cdd, slack):
    """Does any force put the ZMP within ``slack`` of Z_lipm + Delta Z inside the pyramid
    (and f_z under the cap)? HiGHS on the Newton-Euler inequalities, not the package."""
    from scipy.optimize import linprog

    cap = (1.0 - FOOT_LOAD_MARGIN) * settings.mass * GRAVITY
    target, rows, constants = newton_euler.zmp_moment_rows(
        settings.mass, COM, cdd, settings.contact_point, delta)
    weight = settings.mass * newton_euler.G
    # (target - s)(m g - f_z) <= rows f + constants <= (target + s)(m g - f_z)
    A_cone, b_cone = newton_euler.pyramid_rows(R, mu, settings.max_normal_force)
    e_z = np.array([0.0, 0.0, 1.0])
    upper = [rows + np.outer(target + slack, e_z), -rows - np.outer(target - slack, e_z)]
    upper_b = [(target + slack) * weight - constants, constants - (target - slack) * weight]
    A = np.vstack([A_cone, *upper, e_z])
    b = np.concatenate([b_cone, *upper_b, [cap]])
    result = linprog(np.zeros(3), A_ub=A, b_ub=b, bounds=[(None, None)] * 3, method="highs")
    return result.status == 0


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
    # The rates against a separate count: an LP feasibility test per case on the Newton-
    # Euler inequalities (HiGHS, no package code), for QP1 (slack 0) and QP2 (0.02 m).
    # Fails if the sweep misjudges feasibility or miscounts it when it merges chunks.
    chunk = qp_compare.sample_cases(qp_compare.SweepSettings(outer_samples=2), 0, 2)
    for name, slack in (("qp1", 0.0), ("qp2", SETTINGS.slack_bound)):
        count = sum(_feasible_by_lp(SETTINGS, chunk["rotations"][i], float(chunk["mu"][i]),
                                    chunk["delta"][i], chunk["cdd"][i], slack)
                    for i in range(800))
        assert record["results"][f"{name}_success_rate"] * 800 == pytest.approx(count, abs=1e-9)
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
