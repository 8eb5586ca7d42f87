"""QP2, the slack box: the McCormick QP per step solved with daqp, and the exact
vectorized force-space solver (see :mod:`drake_handmpc.contact_force`)."""

from __future__ import annotations

import itertools

import numpy as np

from drake_handmpc.contact_force.common import (
    FEASIBILITY_TOLERANCE_N,
)
from drake_handmpc.core.contacts import friction_pyramid
from drake_handmpc.core.lipm import GRAVITY


def vertical_force_bounds(rotations, mu, max_normal_force, f_z_cap):
    """(lo, hi) (N,) in N: range of world f_z over each pyramid, hi capped at ``f_z_cap``."""
    r = rotations[:, 2, :]
    spread = mu * (np.abs(r[:, 0]) + np.abs(r[:, 1]))
    lo = max_normal_force * np.minimum(0.0, r[:, 2] - spread)
    hi = max_normal_force * np.maximum(0.0, r[:, 2] + spread)
    return lo, np.minimum(hi, f_z_cap)


def mccormick_rows(slack, f_z_lo, f_z_hi):
    """The McCormick envelope of ``W = S_z f_z`` per axis, as ``A x <= b``.

    Over ``x = (f_z, S_x, S_y, W_x, W_y)`` with ``|S_z| <= slack`` (m) and
    ``f_z in [f_z_lo, f_z_hi]`` (N); four rows per axis, x first::

        W >= -s f_z + lo S + s lo ;  W >= s f_z + hi S - s hi
        W <=  s f_z + lo S - s lo ;  W <= -s f_z + hi S + s hi

    Returns:
        (A (8, 5), b (8,)).
    """
    s, lo, hi = slack, f_z_lo, f_z_hi
    A = np.zeros((8, 5))
    for axis in range(2):
        S, W, r = 1 + axis, 3 + axis, 4 * axis
        A[r + 0, [0, S, W]] = [-s, lo, -1.0]
        A[r + 1, [0, S, W]] = [s, hi, -1.0]
        A[r + 2, [0, S, W]] = [-s, -lo, 1.0]
        A[r + 3, [0, S, W]] = [s, -hi, 1.0]
    b = np.tile([-s * lo, s * hi, -s * lo, s * hi], 2)
    return A, b


def qp2_step_matrices(
    rotation, mu, max_normal_force, a, o, p_z, mass, kappa, slack, f_z_lo, f_z_hi
):
    """The literal McCormick QP2 of one step, in daqp's form.

    Variables ``x = (f_z, S_x, S_y, W_x, W_y)`` (N, m, m, N m, N m). The
    world force is ``f = M x + e`` with rows ``f_x = a_x f_z + (m g S_x - W_x) / p_z
    + o_x``, ``f_y`` alike, ``f_z = f_z``.

    Returns:
        dict with H (5,5), f (5,), A (14,5), bupper (19,), blower (19,)
        (the first 5 bounds are simple bounds on x), M (3,5), e (3,).
    """
    mg = mass * GRAVITY
    M = np.zeros((3, 5))
    M[0, 0], M[1, 0], M[2, 0] = a[0], a[1], 1.0
    M[0, 1] = M[1, 2] = mg / p_z
    M[0, 3] = M[1, 4] = -1.0 / p_z
    e = np.array([o[0], o[1], 0.0])
    G = rotation.T @ M
    h = rotation.T @ e
    weights = np.array([1.0, 1.0, kappa])
    H = 2.0 * G.T @ (weights[:, None] * G)
    f = 2.0 * G.T @ (weights * h)
    A_cone, b_cone = friction_pyramid(mu, max_normal_force)
    rows = [A_cone @ G]
    upper = [b_cone - A_cone @ h]
    s, lo, hi = slack, f_z_lo, f_z_hi
    mc, mc_upper = mccormick_rows(s, lo, hi)
    rows.append(mc)
    upper.append(mc_upper)
    A = np.vstack(rows)
    general_upper = np.concatenate(upper)
    w_bound = s * max(abs(lo), abs(hi))
    bupper = np.concatenate([[hi, s, s, w_bound, w_bound], general_upper])
    blower = np.concatenate([[lo, -s, -s, -w_bound, -w_bound], np.full(A.shape[0], -1e30)])
    return {"H": H, "f": f, "A": A, "bupper": bupper, "blower": blower, "M": M, "e": e}


def _solve_qp2_daqp(candidate, a, o, mass, kappa, slack, f_z_cap):
    import daqp

    K = a.shape[0]
    R = candidate.rotation
    lo, hi = vertical_force_bounds(
        R[None], np.array([candidate.mu]), np.array([candidate.max_normal_force]), f_z_cap
    )
    lo, hi = float(lo[0]), float(hi[0])
    p_z = float(candidate.position[2])
    forces = np.zeros((K, 3))
    s_z = np.zeros((K, 2))
    feasible = np.zeros(K, dtype=bool)
    relaxation = np.zeros(K)
    status = []
    A_cone, b_cone = candidate.friction_pyramid()
    for k in range(K):
        qp = qp2_step_matrices(
            R, candidate.mu, candidate.max_normal_force, a[k], o[k], p_z, mass, kappa,
            slack, lo, hi,
        )
        x, _, exitflag, _ = daqp.solve(
            qp["H"], qp["f"], qp["A"], qp["bupper"], qp["blower"], primal_tol=1e-10
        )
        status.append(f"daqp:{exitflag}")
        if exitflag < 1 or not np.all(np.isfinite(x)):
            continue
        force = qp["M"] @ x + qp["e"]
        violation = np.max(A_cone @ (R.T @ force) - b_cone)
        if not violation <= 1e-7 or force[2] > f_z_cap + 1e-7:
            status[-1] += ":cone_violated"
            continue
        feasible[k] = True
        forces[k] = force
        s_z[k] = x[1:3]
        relaxation[k] = np.linalg.norm(x[3:5] - x[1:3] * x[0]) / p_z
    return forces, s_z, feasible, float(np.max(relaxation, initial=0.0)), tuple(status)


# --- QP2 in force space, vectorized exact active-set enumeration -------------------------------

_QP2_ROWS = 11
# Rows 0-3 and 5 all pass through the origin (beta = 0): sets made only of them give y = 0,
# which the empty set already covers. Rows 4 and 5 are parallel (f_n <= f_max, f_n >= 0).
# Rows 7 and 8 (and 9 and 10) active together force f_z = m g, beyond the cap row, when
# the slack bound is positive.
_APEX_ROWS = frozenset({0, 1, 2, 3, 5})
_EXCLUSIVE_PAIRS = ({4, 5},)
_BOX_PAIRS = ({7, 8}, {9, 10})


def _qp2_combos(slack_positive: bool):
    combos = []
    for size in (1, 2, 3):
        for combo in itertools.combinations(range(_QP2_ROWS), size):
            rows = set(combo)
            if rows <= _APEX_ROWS:
                continue
            if any(pair <= rows for pair in _EXCLUSIVE_PAIRS):
                continue
            if slack_positive and any(pair <= rows for pair in _BOX_PAIRS):
                continue
            combos.append(combo)
    return combos


_QP2_COMBOS = {True: _qp2_combos(True), False: _qp2_combos(False)}


def qp2_force_space_constraints(rotations, mu, max_normal_force, a, o, p_z, mass, kappa, slack,
                                f_z_cap):
    """QP2's feasible forces as ``nu . y <= beta`` in scaled surface coordinates.

    ``y = (f_b, f_t, sqrt(kappa) f_n)`` so the cost is ``|y|^2``. Rows: the six
    pyramid rows, ``f_z <= f_z_cap``, and the four ZMP-box rows
    ``+-(f_i - a_i f_z - o_i) <= (s / p_z)(m g - f_z)`` for i = x, y.

    All arguments are flat over n cases: rotations (n,3,3), mu (n,),
    max_normal_force (n,) N, a (n,2), o (n,2) N, p_z (n,) m; mass kg, kappa,
    slack m and f_z_cap N are scalars or (n,).
    Returns:
        (nu (n, 11, 3), beta (n, 11)).
    """
    n = rotations.shape[0]
    root_kappa = np.sqrt(kappa)
    scale = np.array([1.0, 1.0, 1.0])  # world->y: y = D R^T f, D = diag(1, 1, sqrt(kappa))
    nu = np.zeros((n, _QP2_ROWS, 3))
    beta = np.zeros((n, _QP2_ROWS))
    mu = np.broadcast_to(mu, (n,))
    # Pyramid rows in surface coordinates: f_S = D^-1 y.
    inv_root = 1.0 / root_kappa
    nu[:, 0] = np.column_stack([np.ones(n), np.zeros(n), -mu * inv_root])
    nu[:, 1] = np.column_stack([-np.ones(n), np.zeros(n), -mu * inv_root])
    nu[:, 2] = np.column_stack([np.zeros(n), np.ones(n), -mu * inv_root])
    nu[:, 3] = np.column_stack([np.zeros(n), -np.ones(n), -mu * inv_root])
    nu[:, 4, 2] = inv_root
    beta[:, 4] = max_normal_force
    nu[:, 5, 2] = -inv_root
    # World rows n_W . f <= beta become (D^-1 R^T n_W) . y <= beta.
    width = np.broadcast_to(slack, (n,)) / p_z
    weight_room = np.broadcast_to(slack, (n,)) * np.broadcast_to(mass, (n,)) * GRAVITY / p_z
    world = np.zeros((n, 5, 3))
    world[:, 0, 2] = 1.0
    world[:, 1] = np.column_stack([np.ones(n), np.zeros(n), width - a[:, 0]])
    world[:, 2] = np.column_stack([-np.ones(n), np.zeros(n), width + a[:, 0]])
    world[:, 3] = np.column_stack([np.zeros(n), np.ones(n), width - a[:, 1]])
    world[:, 4] = np.column_stack([np.zeros(n), -np.ones(n), width + a[:, 1]])
    surface = np.einsum("nij,nri->nrj", rotations, world)
    surface[..., 2] *= inv_root
    nu[:, 6:] = surface * scale
    beta[:, 6] = f_z_cap
    beta[:, 7] = o[:, 0] + weight_room
    beta[:, 8] = -o[:, 0] + weight_room
    beta[:, 9] = o[:, 1] + weight_room
    beta[:, 10] = -o[:, 1] + weight_room
    return nu, beta


def project_origin_onto_polytope(nu, beta, combos=None):
    """Exact minimizer of |y|^2 subject to ``nu . y <= beta``, in R^3, vectorized.

    Active-set enumeration: for every set of at most three rows, the minimizer
    on that affine subspace, ``y = N^T (N N^T)^-1 beta``, with KKT multipliers
    ``lambda = -2 (N N^T)^-1 beta``. A primal-feasible candidate with
    ``lambda >= 0`` is the optimum (strictly convex cost) and retires its case
    from the later, larger sets. Cases never certified (numerical ties) keep
    the cheapest primal-feasible candidate, which is also exact: the optimum
    lies in the relative interior of some face, whose subspace minimizer it is
    (singular sets are skipped safely, since a multiplier set with linearly
    independent rows always exists). No feasible candidate means infeasible.

    Args:
        nu: (n, m, 3). beta: (n, m). combos: row sets to try (default: all of
            size 1 to 3).
    Returns:
        (y (n, 3), feasible (n,) bool, cost (n,) with inf where infeasible).
    """
    n, m = beta.shape
    if combos is None:
        combos = [c for size in (1, 2, 3) for c in itertools.combinations(range(m), size)]
    best = np.full(n, np.inf)
    best_y = np.zeros((n, 3))
    open_cases = np.arange(n)
    tolerance_all = FEASIBILITY_TOLERANCE_N * (1.0 + np.abs(beta))
    multiplier_tolerance = 1e-12

    # The empty active set: y = 0, optimal wherever it is feasible.
    zero_ok = np.all(beta >= -tolerance_all, axis=1)
    best[zero_ok] = 0.0
    open_cases = open_cases[~zero_ok]
    size = 0
    for position, combo in enumerate(combos):
        if len(combo) != size:
            size = len(combo)
            if open_cases.size == 0:
                break
            nu_o = nu[open_cases]
            beta_o = beta[open_cases]
            tol_o = tolerance_all[open_cases]
            norms = np.einsum("nmj,nmj->nm", nu_o, nu_o)
            certified = np.zeros(open_cases.size, dtype=bool)
        if len(combo) == 1:
            (i,) = combo
            valid = norms[:, i] > 1e-18
            y = nu_o[:, i] * (beta_o[:, i] / np.where(valid, norms[:, i], 1.0))[:, None]
            positive = beta_o[:, i] <= multiplier_tolerance
        elif len(combo) == 2:
            i, j = combo
            gij = np.einsum("nj,nj->n", nu_o[:, i], nu_o[:, j])
            det = norms[:, i] * norms[:, j] - gij * gij
            valid = det > 1e-12 * norms[:, i] * norms[:, j]
            safe = np.where(valid, det, 1.0)
            li = (norms[:, j] * beta_o[:, i] - gij * beta_o[:, j]) / safe
            lj = (norms[:, i] * beta_o[:, j] - gij * beta_o[:, i]) / safe
            y = nu_o[:, i] * li[:, None] + nu_o[:, j] * lj[:, None]
            # lambda = -2 (li, lj): both must be >= 0.
            positive = (li <= multiplier_tolerance) & (lj <= multiplier_tolerance)
        else:
            i, j, k = combo
            cjk = np.cross(nu_o[:, j], nu_o[:, k])
            cki = np.cross(nu_o[:, k], nu_o[:, i])
            cij = np.cross(nu_o[:, i], nu_o[:, j])
            det = np.einsum("nj,nj->n", nu_o[:, i], cjk)
            scale = np.sqrt(norms[:, i] * norms[:, j] * norms[:, k])
            valid = np.abs(det) > 1e-9 * scale
            safe = np.where(valid, det, 1.0)
            y = (
                cjk * beta_o[:, i, None] + cki * beta_o[:, j, None] + cij * beta_o[:, k, None]
            ) / safe[:, None]
            # y = N^T mu with N N^T mu = beta; lambda = -2 mu. mu = N^-T y.
            mu_i = np.einsum("nj,nj->n", y, cjk) / safe
            mu_j = np.einsum("nj,nj->n", y, cki) / safe
            mu_k = np.einsum("nj,nj->n", y, cij) / safe
            positive = (
                (mu_i <= multiplier_tolerance)
                & (mu_j <= multiplier_tolerance)
                & (mu_k <= multiplier_tolerance)
            )
        violation = np.einsum("nmj,nj->nm", nu_o, y) - beta_o
        ok = valid & np.all(violation <= tol_o, axis=1)
        cost = np.where(ok, np.einsum("nj,nj->n", y, y), np.inf)
        current = best[open_cases]
        better = cost < current
        best[open_cases] = np.where(better, cost, current)
        best_y[open_cases] = np.where(better[:, None], y, best_y[open_cases])
        certified |= ok & positive
        if position + 1 == len(combos) or len(combos[position + 1]) != size:
            open_cases = open_cases[~certified]
    feasible = np.isfinite(best)
    return np.where(feasible[:, None], best_y, 0.0), feasible, best


def solve_qp2_force_space(rotations, mu, max_normal_force, a, o, p_z, mass, kappa, slack,
                          f_z_cap):
    """QP2's optimal force by exact enumeration in force space, flat over n cases.

    Same arguments as :func:`qp2_force_space_constraints`.
    Returns:
        (forces (n, 3) world N, feasible (n,), cost (n,) N^2 inf where infeasible,
        s_star (n, 2) m: the exact slack that reproduces the force through eq. 8).
    """
    nu, beta = qp2_force_space_constraints(
        rotations, mu, max_normal_force, a, o, p_z, mass, kappa, slack, f_z_cap
    )
    slack_positive = bool(np.all(np.asarray(slack) > 0.0))
    y, feasible, cost = project_origin_onto_polytope(nu, beta, _QP2_COMBOS[slack_positive])
    surface = y.copy()
    surface[:, 2] /= np.sqrt(kappa)
    forces = np.einsum("nij,nj->ni", rotations, surface)
    forces = np.where(feasible[:, None], forces, 0.0)
    # f_xy = a f_z + o + S* (m g - f_z) / p_z  =>  S* = p_z (f_xy - a f_z - o) / (m g - f_z).
    mg = np.broadcast_to(mass, (forces.shape[0],)) * GRAVITY
    s_star = (
        p_z[:, None] * (forces[:, :2] - a * forces[:, 2:3] - o) / (mg - forces[:, 2])[:, None]
    )
    s_star = np.where(feasible[:, None], s_star, 0.0)
    return forces, feasible, cost, s_star
