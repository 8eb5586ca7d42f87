"""QP1 vs QP2 over 2,000,000 random cases (the paper's Sec. V-B sweep).

The paper sweeps "5,000 random friction cone orientations and CoM
accelerations" against mu in [0.1, 1] and Delta Z in [-0.05, 0.05] with the
QP2 slack bound 0.02 m, 2,000,000 cases in all, but does not say how the cases
are drawn or where the contact point is. This command samples them as follows
(also written into the printout and results.json):

- Outer samples j = 0 .. n_outer - 1 (5,000 by default), each with its own
  generator ``numpy.random.default_rng([seed, j])``, draw in this order:
  the surface frame R_WS uniformly on SO(3) (a normalized 4-D standard
  normal quaternion, i.e. Haar measure), then the CoM acceleration
  (cdd_x, cdd_y) uniformly in [-a, a]^2 with a = 2 m/s^2.
- Each outer sample is crossed with a fixed grid of 400 inner cases:
  mu in {0.1, 0.4, 0.7, 1.0} x Delta Z_x in linspace(-0.05, 0.05, 10) x
  Delta Z_y in linspace(-0.05, 0.05, 10) m (inner index = mu-major, then x, y).
- Fixed for every case: mass 62.5 kg and CoM (0, 0, 0.78) m (the paper's
  robot), contact point p = (0.45, 0, 1.0) m, f_n_max = 200 N, kappa = 1, QP2
  slack bound s = 0.02 m, one MPC step (K = 1).

A case succeeds when the QP has a solution (its feasible set is non-empty);
"average force" is the mean |f| in N over the successful cases. QP1 is solved
in closed form and QP2 by the exact vectorized force-space solver of
:mod:`drake_handmpc.contact_force` (equal to the McCormick QP's optimum; the
tests check it against daqp). The relaxation force error is measured with daqp
on the literal 5-variable McCormick QP for the first few QP2-feasible cases of
every chunk: ``max |W - S_z f_z| / p_z`` for the (S_z, W) daqp returns (the
McCormick envelope is tight in force space, so the exact slack S* reproduces
every relaxed force with zero error; the number only reflects daqp's choice
among equal-cost solutions).

The per-chunk work is the pure function :func:`evaluate_cases` on the arrays
of :func:`sample_cases`; :func:`chunk_worker` wraps both for a sweep runner
(JSON in, mergeable JSON summary out).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from drake_handmpc.contact_force import (
    FOOT_LOAD_MARGIN,
    force_line,
    qp1_closed_form,
    qp2_force_space_constraints,
    qp2_step_matrices,
    solve_qp2_force_space,
    vertical_force_bounds,
)
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.core.validation import require_positive, require_positive_int
from drake_handmpc.sweeps import (
    add_executor_arguments,
    run_sweep_cli,
    save_figure,
    sweep_kwargs_from_args,
    write_derived,
)

PAPER = {
    "qp1_success_rate": 0.361,
    "qp1_average_force_n": 28.0,
    "qp2_success_rate": 0.736,
    "qp2_average_force_n": 11.7,
    "max_relaxation_force_error_n": 0.037,
    "cases": 2_000_000,
}
MU_GRID = (0.1, 0.4, 0.7, 1.0)
DELTA_GRID = tuple(np.linspace(-0.05, 0.05, 10).tolist())
INNER = len(MU_GRID) * len(DELTA_GRID) ** 2  # 400


@dataclass(frozen=True)
class SweepSettings:
    """Everything that defines the sweep; see the module docstring for the sampling."""

    outer_samples: int = 5000  # random (R_WS, cdd) draws; cases = 400 x this
    seed: int = 2018
    mass: float = 62.5  # kg
    com_height: float = 0.78  # m
    contact_point: tuple[float, float, float] = (0.45, 0.0, 1.0)  # m
    max_normal_force: float = 200.0  # N
    kappa: float = 1.0
    slack_bound: float = 0.02  # m
    acceleration_bound: float = 2.0  # m/s^2, cdd uniform in [-a, a]^2
    relaxation_checks_per_chunk: int = 10  # daqp solves of the literal McCormick QP

    def validate(self) -> SweepSettings:
        require_positive_int("outer_samples", self.outer_samples)
        require_positive("mass", self.mass)
        require_positive("com_height", self.com_height)
        require_positive("contact_point p_z", self.contact_point[2])
        require_positive("max_normal_force", self.max_normal_force)
        require_positive("kappa", self.kappa)
        require_positive("slack_bound", self.slack_bound)
        require_positive("acceleration_bound", self.acceleration_bound)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not (
                0 <= self.seed < 2**32):
            # numpy's default_rng([seed, j]) refuses a negative seed, inside every worker
            raise ConfigError(f"seed={self.seed!r} must be an integer in [0, 2^32)")
        return self

    @property
    def cases(self) -> int:
        return self.outer_samples * INNER


def sampling_description(settings: SweepSettings) -> str:
    """One paragraph stating exactly how the cases are drawn."""
    return (
        f"{settings.outer_samples} outer samples j, each from numpy default_rng([{settings.seed}, "
        f"j]): R_WS Haar-uniform on SO(3) (normalized 4-D standard normal quaternion), then CoM "
        f"acceleration uniform in [-{settings.acceleration_bound}, "
        f"{settings.acceleration_bound}]^2 m/s^2; each crossed with mu in {list(MU_GRID)} x "
        f"Delta Z_x, Delta Z_y in linspace(-0.05, 0.05, 10) m (400 inner cases) = "
        f"{settings.cases} cases. Fixed: mass {settings.mass} kg, CoM (0, 0, "
        f"{settings.com_height}) m, contact point {list(settings.contact_point)} m, f_n_max "
        f"{settings.max_normal_force} N, kappa {settings.kappa}, slack bound "
        f"{settings.slack_bound} m, K = 1."
    )


def _random_rotations(quaternions: np.ndarray) -> np.ndarray:
    q = quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def sample_cases(settings: SweepSettings, first_outer: int, stop_outer: int) -> dict:
    """The cases of outer samples [first_outer, stop_outer), as flat arrays.

    Returns a dict with rotations (n,3,3), mu (n,), delta (n,2) m, cdd (n,2)
    m/s^2, outer (n,) int, mu_index (n,) int, where n = 400 (stop - first).
    Outer sample j is reproducible on its own (its generator is seeded by j).
    """
    quaternions, accelerations = [], []
    bound = settings.acceleration_bound
    for j in range(first_outer, stop_outer):
        rng = np.random.default_rng([settings.seed, j])
        quaternions.append(rng.standard_normal(4))
        accelerations.append(rng.uniform(-bound, bound, 2))
    outer_count = stop_outer - first_outer
    rotations = _random_rotations(np.array(quaternions).reshape(outer_count, 4))
    accelerations = np.array(accelerations).reshape(outer_count, 2)
    mu_index, dx_index, dy_index = np.meshgrid(
        np.arange(len(MU_GRID)), np.arange(len(DELTA_GRID)), np.arange(len(DELTA_GRID)),
        indexing="ij",
    )
    mu_index, dx_index, dy_index = mu_index.ravel(), dx_index.ravel(), dy_index.ravel()
    grid = np.asarray(DELTA_GRID)
    outer = np.repeat(np.arange(first_outer, stop_outer), INNER)
    local = outer - first_outer
    return {
        "rotations": rotations[local],
        "mu": np.tile(np.asarray(MU_GRID)[mu_index], outer_count),
        "delta": np.tile(np.column_stack([grid[dx_index], grid[dy_index]]), (outer_count, 1)),
        "cdd": accelerations[local],
        "outer": outer,
        "mu_index": np.tile(mu_index, outer_count),
    }


def evaluate_cases(chunk_params: dict, settings: SweepSettings | None = None) -> dict:
    """QP1 and QP2 on every case of a chunk (pure: arrays in, arrays out).

    Args:
        chunk_params: the dict of :func:`sample_cases`.
        settings: the fixed parameters (defaults: :class:`SweepSettings`).
    Returns:
        dict of (n,) arrays: qp1_feasible, qp1_force_n (|f|, nan-free: 0 where
        infeasible), qp1_cost, qp1_interval_n (length in N of QP1's feasible f_z
        interval), qp2_feasible, qp2_force_n, qp2_cost, and (n, 3) qp1_forces,
        qp2_forces in N.
    """
    settings = settings or SweepSettings()
    rotations = chunk_params["rotations"]
    n = rotations.shape[0]
    mass = settings.mass
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * mass * GRAVITY
    p = np.asarray(settings.contact_point, dtype=float)
    com = np.tile([0.0, 0.0, settings.com_height], (n, 1))
    mu = chunk_params["mu"]
    f_max = np.full(n, settings.max_normal_force)
    # force_line broadcasts (candidates, steps): use one candidate, n "steps".
    a, o = force_line(p[None], chunk_params["delta"], com, chunk_params["cdd"], mass)
    a, o = a[0], o[0]
    # qp1_closed_form works on (candidates, steps): here n candidates of one step.
    f_z, feasible1, cost1, _, lower, upper = qp1_closed_form(
        rotations, mu, f_max, a[:, None], o[:, None], settings.kappa, f_z_cap,
    )
    f_z, feasible1, cost1 = f_z[:, 0], feasible1[:, 0], cost1[:, 0]
    interval = np.where(feasible1, np.maximum(upper[:, 0] - lower[:, 0], 0.0), 0.0)
    forces1 = np.where(feasible1[:, None],
                       np.column_stack([a * f_z[:, None] + o, f_z]), 0.0)
    forces2, feasible2, cost2, _ = solve_qp2_force_space(
        rotations, mu, f_max, a, o, np.full(n, p[2]), mass, settings.kappa,
        settings.slack_bound, f_z_cap,
    )
    return {
        "qp1_feasible": feasible1,
        "qp1_force_n": np.linalg.norm(forces1, axis=1),
        "qp1_cost": np.where(feasible1, cost1, 0.0),
        "qp1_forces": forces1,
        "qp1_interval_n": interval,
        "qp2_feasible": feasible2,
        "qp2_force_n": np.linalg.norm(forces2, axis=1),
        "qp2_cost": np.where(feasible2, cost2, 0.0),
        "qp2_forces": forces2,
    }


def relaxation_check(chunk_params: dict, results: dict, settings: SweepSettings, count: int):
    """daqp on the literal McCormick QP2 for the first ``count`` QP2-feasible cases.

    Returns (max relaxation force error in N, max relative cost difference to
    the enumeration, number checked, number where daqp disagreed on feasibility).
    """
    import daqp

    mass = settings.mass
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * mass * GRAVITY
    p = np.asarray(settings.contact_point, dtype=float)
    indices = np.flatnonzero(results["qp2_feasible"])[:count]
    worst_error = worst_cost = 0.0
    disagreements = 0
    for index in indices:
        R = chunk_params["rotations"][index]
        mu = float(chunk_params["mu"][index])
        com = np.array([[0.0, 0.0, settings.com_height]])
        a, o = force_line(p[None], chunk_params["delta"][index][None], com,
                          chunk_params["cdd"][index][None], mass)
        lo, hi = vertical_force_bounds(R[None], np.array([mu]),
                                       np.array([settings.max_normal_force]), f_z_cap)
        qp = qp2_step_matrices(R, mu, settings.max_normal_force, a[0, 0], o[0, 0], p[2], mass,
                               settings.kappa, settings.slack_bound, float(lo[0]), float(hi[0]))
        x, _, exitflag, _ = daqp.solve(qp["H"], qp["f"], qp["A"], qp["bupper"], qp["blower"],
                                       primal_tol=1e-10)
        if exitflag < 1:
            disagreements += 1
            continue
        force = qp["M"] @ x + qp["e"]
        surface = force @ R
        cost = surface[0] ** 2 + surface[1] ** 2 + settings.kappa * surface[2] ** 2
        reference = results["qp2_cost"][index]
        worst_cost = max(worst_cost, abs(cost - reference) / (1.0 + reference))
        worst_error = max(worst_error, float(np.linalg.norm(x[3:5] - x[1:3] * x[0]) / p[2]))
    return worst_error, worst_cost, int(len(indices)), disagreements


def summarize(chunk_params: dict, results: dict) -> dict:
    """Mergeable sums per mu value (lists indexed like MU_GRID)."""
    summary = {}
    for name in ("qp1", "qp2"):
        feasible = results[f"{name}_feasible"]
        summary[f"{name}_success"] = np.bincount(
            chunk_params["mu_index"], weights=feasible, minlength=len(MU_GRID)
        ).tolist()
        summary[f"{name}_force_sum"] = np.bincount(
            chunk_params["mu_index"], weights=results[f"{name}_force_n"], minlength=len(MU_GRID)
        ).tolist()
    summary["cases"] = np.bincount(chunk_params["mu_index"], minlength=len(MU_GRID)).tolist()
    return summary


def chunk_worker(params: dict) -> dict:
    """Sweep-runner worker: {"first_outer", "stop_outer", "settings": {...}} -> summary dict."""
    settings_fields = dict(params.get("settings", {}))
    if "contact_point" in settings_fields:
        settings_fields["contact_point"] = tuple(settings_fields["contact_point"])
    settings = SweepSettings(**settings_fields)
    chunk = sample_cases(settings, int(params["first_outer"]), int(params["stop_outer"]))
    results = evaluate_cases(chunk, settings)
    summary = summarize(chunk, results)
    error, cost_gap, checked, disagreements = relaxation_check(
        chunk, results, settings, settings.relaxation_checks_per_chunk
    )
    summary.update(relaxation_error_n=error, daqp_cost_gap=cost_gap, daqp_checked=checked,
                   daqp_disagreements=disagreements)
    return summary


def merge(summaries) -> dict:
    """Adds chunk summaries; maxima for the daqp checks."""
    total = None
    for summary in summaries:
        if total is None:
            total = {k: (list(v) if isinstance(v, list) else v) for k, v in summary.items()}
            continue
        for key, value in summary.items():
            if isinstance(value, list):
                total[key] = [x + y for x, y in zip(total[key], value, strict=True)]
            elif key in ("relaxation_error_n", "daqp_cost_gap"):
                total[key] = max(total[key], value)
            else:
                total[key] += value
    return total


WORKER = "drake_handmpc.experiments.qp_compare:chunk_worker"
"""The sweep-runner worker of one chunk (see :func:`chunk_worker`)."""


def chunk_cases(settings: SweepSettings, chunk_outer: int = 50) -> list[dict]:
    """The sweep grid: one case per chunk of ``chunk_outer`` outer samples."""
    settings.validate()
    chunk_outer = require_positive_int("chunk_outer", chunk_outer)
    return [{"first_outer": first, "stop_outer": min(first + chunk_outer, settings.outer_samples),
             "settings": asdict(settings)}
            for first in range(0, settings.outer_samples, chunk_outer)]


def statistics(settings: SweepSettings, merged: dict) -> dict:
    """Rates and averages from a merged summary, overall and per mu."""
    cases = np.asarray(merged["cases"], dtype=float)
    out = {"cases": int(cases.sum())}
    for name in ("qp1", "qp2"):
        success = np.asarray(merged[f"{name}_success"], dtype=float)
        force = np.asarray(merged[f"{name}_force_sum"], dtype=float)
        out[f"{name}_success_rate"] = float(success.sum() / cases.sum())
        out[f"{name}_average_force_n"] = float(force.sum() / max(success.sum(), 1.0))
        out[f"{name}_per_mu"] = [
            {"mu": mu, "cases": int(c), "success_rate": float(s / c),
             "average_force_n": float(f / s) if s else math.nan}
            for mu, c, s, f in zip(MU_GRID, cases, success, force, strict=True)
        ]
    out["max_relaxation_force_error_n"] = float(merged["relaxation_error_n"])
    out["relaxation_checks"] = int(merged["daqp_checked"])
    out["daqp_vs_enumeration_max_relative_cost_gap"] = float(merged["daqp_cost_gap"])
    out["daqp_feasibility_disagreements"] = int(merged["daqp_disagreements"])
    return out


# --- figure: one case, QP1's line against QP2's volume (paper Fig. 6) -----------------------


def feasible_polytope_faces(rotation, mu, a, o, settings: SweepSettings) -> list[np.ndarray]:
    """World-frame faces (each a (V_i, 3) polygon in N, ordered) of QP2's feasible set."""
    import itertools

    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * settings.mass * GRAVITY
    nu, beta = qp2_force_space_constraints(
        rotation[None], np.array([mu]), np.array([settings.max_normal_force]), a[None], o[None],
        np.array([settings.contact_point[2]]), settings.mass, settings.kappa,
        settings.slack_bound, f_z_cap,
    )
    # nu . y with y = D R^T f: world normal = R D nu.
    scale = np.array([1.0, 1.0, np.sqrt(settings.kappa)])
    normals = (rotation @ (scale[:, None] * nu[0].T)).T
    rhs = beta[0]
    vertices = []
    for i, j, k in itertools.combinations(range(len(rhs)), 3):
        N = normals[[i, j, k]]
        if abs(np.linalg.det(N)) < 1e-9:
            continue
        point = np.linalg.solve(N, rhs[[i, j, k]])
        if np.all(normals @ point <= rhs + 1e-7 * (1 + np.abs(rhs))):
            vertices.append(point)
    vertices = np.array(vertices).reshape(-1, 3)
    faces = []
    for row in range(len(rhs)):
        # The vertices on this constraint's plane form one face; order them by angle.
        on_plane = np.abs(vertices @ normals[row] - rhs[row]) <= 1e-6 * (1 + abs(rhs[row]))
        polygon = np.unique(np.round(vertices[on_plane], 9), axis=0)
        if len(polygon) < 3:
            continue
        centre = polygon.mean(axis=0)
        u = polygon[0] - centre
        u /= np.linalg.norm(u)
        w = np.cross(normals[row] / np.linalg.norm(normals[row]), u)
        angles = np.arctan2((polygon - centre) @ w, (polygon - centre) @ u)
        faces.append(polygon[np.argsort(angles)])
    return faces


def plot_case(path: Path, settings: SweepSettings, chunk: dict, results: dict, index: int):
    """Fig. 6 in spirit: QP1's feasible segment against QP2's feasible volume, one case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    R = chunk["rotations"][index]
    mu = float(chunk["mu"][index])
    p = np.asarray(settings.contact_point)
    com = np.array([[0.0, 0.0, settings.com_height]])
    a, o = force_line(p[None], chunk["delta"][index][None], com, chunk["cdd"][index][None],
                      settings.mass)
    a, o = a[0, 0], o[0, 0]
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * settings.mass * GRAVITY
    *_, lower, upper = qp1_closed_form(R[None], np.array([mu]),
                                       np.array([settings.max_normal_force]), a[None, None],
                                       o[None, None], settings.kappa, f_z_cap)
    faces = feasible_polytope_faces(R, mu, a, o, settings)
    # Draw the pyramid only up to 1.3 x the largest normal force of the feasible set, so
    # the sets stay readable (the full pyramid reaches f_n_max).
    extent = max((float(np.max(face @ R[:, 2])) for face in faces), default=0.0)
    fmax = min(settings.max_normal_force, max(1.3 * extent, 1.0))
    figure = plt.figure(figsize=(11, 5))
    for panel, title in enumerate(("QP1: exact shift (a segment)", "QP2: slack box (a volume)")):
        axes = figure.add_subplot(1, 2, panel + 1, projection="3d")
        # The friction pyramid, truncated for display (see above).
        corners = np.array([[sb * mu, st * mu, 1.0] for sb, st in
                            ((1, 1), (-1, 1), (-1, -1), (1, -1))]) * fmax
        corners_W = corners @ R.T
        for c in corners_W:
            axes.plot(*np.column_stack([np.zeros(3), c]), color="0.6", lw=0.8)
        ring = np.vstack([corners_W, corners_W[:1]])
        axes.plot(ring[:, 0], ring[:, 1], ring[:, 2], color="0.6", lw=0.8)
        if panel == 0:
            if lower[0, 0] <= upper[0, 0]:
                zs = np.linspace(lower[0, 0], upper[0, 0], 2)
                # Clip the segment to the drawn part of the pyramid.
                scale = np.array([a[0], a[1], 1.0]) @ R[:, 2]
                offset = np.array([o[0], o[1], 0.0]) @ R[:, 2]
                if scale > 1e-12:  # f_n = scale z + offset <= fmax
                    zs[1] = max(zs[0], min(zs[1], (fmax - offset) / scale))
                elif scale < -1e-12:
                    zs[0] = min(zs[1], max(zs[0], (fmax - offset) / scale))
                segment = np.column_stack([a[0] * zs + o[0], a[1] * zs + o[1], zs])
                axes.plot(*segment.T, color="tab:blue", lw=3, label="feasible forces")
            axes.scatter(*results["qp1_forces"][index], color="k", s=30, label="optimum")
        else:
            if faces:
                axes.add_collection3d(Poly3DCollection(faces, alpha=0.35, facecolor="tab:orange",
                                                       edgecolor="tab:orange", lw=0.3))
            axes.scatter(*results["qp2_forces"][index], color="k", s=30, label="optimum")
        axes.scatter(0, 0, 0, color="tab:red", s=15, label="zero force")
        axes.set_xlabel("f_x [N]")
        axes.set_ylabel("f_y [N]")
        axes.set_zlabel("f_z [N]")
        axes.set_title(title)
        axes.legend(loc="upper left", fontsize=7)
    delta = chunk["delta"][index]
    figure.suptitle(
        f"One case: mu = {mu}, Delta Z = ({delta[0]:+.3f}, {delta[1]:+.3f}) m, "
        f"cdd = ({chunk['cdd'][index][0]:+.2f}, {chunk['cdd'][index][1]:+.2f}) m/s^2; "
        f"|f| QP1 {results['qp1_force_n'][index]:.1f} N, QP2 {results['qp2_force_n'][index]:.1f} N"
    )
    figure.tight_layout()
    save_figure(figure, path, Path(path).parent / "chunks", dpi=120)
    plt.close(figure)


def pick_figure_case(results: dict) -> int:
    """A clear picture: both succeed, QP2 needs force but >= 20 % less, QP1 segment longest."""
    both = results["qp1_feasible"] & results["qp2_feasible"]
    force1, force2 = results["qp1_force_n"], results["qp2_force_n"]
    saves = (force2 <= 0.8 * force1) & (force2 > 1.0)
    score = np.where(both & saves, results["qp1_interval_n"], -np.inf)
    if not np.any(np.isfinite(score)):
        score = np.where(both, results["qp1_interval_n"], -np.inf)
    if not np.any(np.isfinite(score)):
        return int(np.argmax(results["qp2_feasible"]))
    return int(np.argmax(score))


# --- CLI ---------------------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/qp_compare"),
                        help="output folder (default out/qp_compare)")
    from drake_handmpc.core.validation import positive_int_arg, seed_arg

    parser.add_argument("--cases", type=positive_int_arg, default=PAPER["cases"],
                        help="number of cases, rounded up to a multiple of 400 (default 2e6)")
    parser.add_argument("--seed", type=seed_arg, default=2018,
                        help="random seed, an integer in [0, 2^32) (default 2018)")
    parser.add_argument("--chunk-outer", type=positive_int_arg, default=50,
                        help="outer samples per chunk (x400 cases, default 50); one sweep case "
                             "per chunk")
    add_executor_arguments(parser)


def run(args) -> int:
    outer = max(1, math.ceil(args.cases / INNER))
    settings = SweepSettings(outer_samples=outer, seed=args.seed).validate()
    out = Path(args.out)
    description = sampling_description(settings)
    print(f"qp-compare: {settings.cases} cases\n  sampling: {description}")
    start = time.perf_counter()
    # Chunks go through the shared sweep runner: resumable, any executor; its per-chunk
    # records live in out/chunks (a rerun with the same settings resumes there).
    sweep, code = run_sweep_cli(chunk_cases(settings, args.chunk_outer), WORKER, out / "chunks",
                                args, sweep_name="qp-compare", outputs=[
                                    out / "results.json", out / "per_mu.csv",
                                    out / "fig6_feasible_sets.png"])
    if sweep is None:
        return code
    if sweep.failed:
        for record in sweep.failed:
            print(f"chunk {record['case']} failed: {record['error']['type']}: "
                  f"{record['error']['message']}", file=sys.stderr)
        print(f"{len(sweep.failed)} chunk(s) failed; rerun with --retry-failed", file=sys.stderr)
        return 1
    merged = merge(record["result"] for record in sweep.ok)
    elapsed = time.perf_counter() - start
    workers = sweep_kwargs_from_args(args)
    stats = statistics(settings, merged)
    record = {
        "settings": asdict(settings),
        "sampling": description,
        "mu_grid": list(MU_GRID),
        "delta_grid_m": list(DELTA_GRID),
        "results": stats,
        "paper": PAPER,
        "elapsed_s": elapsed,
        "executor": workers["executor"],
        "workers": workers["workers"],
    }
    text = json.dumps(record, indent=2)
    write_derived(out / "results.json", lambda path: path.write_text(text), out / "chunks")

    def write_per_mu(path):
        with open(path, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["mu", "cases", "qp1_success_rate", "qp1_average_force_n",
                             "qp2_success_rate", "qp2_average_force_n"])
            for row1, row2 in zip(stats["qp1_per_mu"], stats["qp2_per_mu"], strict=True):
                writer.writerow([row1["mu"], row1["cases"], f"{row1['success_rate']:.6f}",
                                 f"{row1['average_force_n']:.4f}",
                                 f"{row2['success_rate']:.6f}", f"{row2['average_force_n']:.4f}"])

    write_derived(out / "per_mu.csv", write_per_mu, out / "chunks")
    # The figure: one case from the first outer sample's chunk.
    chunk = sample_cases(settings, 0, min(outer, 5))
    results = evaluate_cases(chunk, settings)
    plot_case(out / "fig6_feasible_sets.png", settings, chunk, results, pick_figure_case(results))
    print(f"{'':10s} {'success':>10s} {'paper':>8s} {'avg |f| [N]':>12s} {'paper':>7s}")
    for name in ("qp1", "qp2"):
        print(f"{name.upper():10s} {100 * stats[f'{name}_success_rate']:9.1f}% "
              f"{100 * PAPER[f'{name}_success_rate']:7.1f}% "
              f"{stats[f'{name}_average_force_n']:12.1f} {PAPER[f'{name}_average_force_n']:7.1f}")
    print(f"max relaxation force error (daqp, {stats['relaxation_checks']} McCormick QPs): "
          f"{stats['max_relaxation_force_error_n']:.4f} N (paper 0.037 N)")
    print(f"daqp vs enumeration: max relative cost gap "
          f"{stats['daqp_vs_enumeration_max_relative_cost_gap']:.2e}, feasibility "
          f"disagreements {stats['daqp_feasibility_disagreements']}")
    print(f"elapsed {elapsed:.1f} s ({workers['executor']} executor); wrote {out}/results.json, "
          f"per_mu.csv, fig6_feasible_sets.png")
    return 0
