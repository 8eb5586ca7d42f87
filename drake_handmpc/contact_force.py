"""The hand-contact force of the paper's Sec. IV-C: QP1 (exact ZMP shift) and QP2 (slack box).

Given the ZMP shift ``Delta Z`` (K, 2) that Stage 1 asks for, one candidate
contact point ``p`` with surface frame ``R_WS = [b t n]``, and the CoM plan,
find per step the force ``f`` (on the robot, world frame, N) that minimizes
``f_b^2 + f_t^2 + kappa f_n^2`` inside the candidate's friction pyramid.

QP1: eq. 8 makes the force a line in the world-z component f_z,
``f_xy = a f_z + o`` with ``a = (p_xy + c_z cdd_xy / g - c_xy - DZ) / p_z`` and
``o = m g DZ / p_z``. In the surface frame ``f_S = R_WS^T f = g f_z + h`` is
still affine in f_z, so the cost is a 1-D convex quadratic and every pyramid
row a half-line: the optimum is the unconstrained minimizer clamped to an
interval. Solved exactly in closed form, vectorized over steps (and, in
:mod:`contact_planner`, over candidates).

QP2: the ZMP may land anywhere in a box ``|S_z| <= s`` around the target.
Replacing DZ by DZ + S_z in eq. 8 gives (derived here; the paper's printed
equation has the opposite sign on the S_z f_z term)::

    f_xy = a f_z + o + (m g S_z - S_z f_z) / p_z .

With ``W = S_z f_z`` relaxed by its four McCormick inequalities over
``S_z in [-s, s]`` and ``f_z in [f_z_lo, f_z_hi]`` (the range of f_z over the
pyramid, capped below m g), each step is a QP in ``x = (f_z, S_x, S_y, W_x,
W_y)``, solved with daqp. ``relaxation_force_error_n`` is
``max |W - S_z f_z| / p_z``: how far the returned force is from the force the
exact bilinear map gives with the returned S_z and f_z.

A fact used by the vectorized solver :func:`solve_qp2_force_space`: the
McCormick envelope of one bilinear term over a box is the convex hull of the
four corner points, whose image under ``u = m g S - W`` at fixed f_z is exactly
``|u| <= s (m g - f_z)``. The relaxation therefore loses nothing in force
space: every relaxed force is reached exactly by the slack
``S* = (m g S - W) / (m g - f_z)``, which lies in the box. The optimal force and
cost of the relaxed QP equal those of the 3-variable QP in f with the linear
constraints ``|f_i - a_i f_z - o_i| <= (s / p_z)(m g - f_z)``. The tests check
this equality against daqp on the literal 5-variable QP; the non-zero
relaxation error only reflects which of the equal-cost (S_z, W) a solver
returns.

Infeasible steps: a step whose constraints admit no force is marked
``feasible[k] = False`` and gets zero force (the hand pushes only where it
helps within its cone); the result is then infeasible as a whole
(``success`` False, ``cost`` inf), because the planner's MIQP requires the
friction cone at every step of the chosen candidate. ``feasible_cost`` still
sums the feasible steps for diagnostics.

Units: m, s, kg, N throughout. Nothing here prints.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from drake_handmpc.contacts import ContactCandidate, friction_pyramid, pyramid_rows_world
from drake_handmpc.errors import ConfigError
from drake_handmpc.lipm import GRAVITY
from drake_handmpc.validation import require_finite_array, require_nonnegative, require_positive

FOOT_LOAD_MARGIN = 0.05
"""The hand may carry at most (1 - 0.05) m g upward: the feet keep 5 % of the weight.

Eq. 7 divides by m g - f_z; near zero the ZMP is undefined and the feet unloaded.
"""

FEASIBILITY_TOLERANCE_N = 1e-9
"""Slack in N (or N per unit coefficient) allowed on a constraint row when deciding feasibility."""

FORMULATIONS = ("qp1", "qp2")
QP2_METHODS = ("daqp", "enumerate")


@dataclass(frozen=True)
class ContactForceResult:
    """The force a single candidate must apply over the K steps of a Delta Z trajectory.

    Fields:
        formulation: "qp1" or "qp2".
        forces: (K, 3) force on the robot at the contact, world frame, N (zero where infeasible).
        surface_forces: (K, 3) the same force as (f_b, f_t, f_n), N.
        s_z: (K, 2) the slack S_z in m (zeros for QP1 and infeasible steps).
        zmp_shift: (K, 2) the shift eq. 7 gives for ``forces``, m (Delta Z + S* for QP2).
        feasible: (K,) bool per step.
        step_costs: (K,) f_b^2 + f_t^2 + kappa f_n^2 in N^2 (inf where infeasible).
        cost: sum of step_costs in N^2, inf unless every step is feasible.
        feasible_cost: sum over the feasible steps only, N^2.
        relaxation_force_error_n: QP2 only (0 for QP1): max over steps of
            |W - S_z f_z| / p_z in N, the gap between the returned force and the
            exact bilinear map with the returned S_z and f_z.
        solver_status: tuple of K short strings (e.g. "closed_form", "daqp:1").
    """

    formulation: str
    forces: np.ndarray
    surface_forces: np.ndarray
    s_z: np.ndarray
    zmp_shift: np.ndarray
    feasible: np.ndarray
    step_costs: np.ndarray
    cost: float
    feasible_cost: float
    relaxation_force_error_n: float
    solver_status: tuple[str, ...]

    @property
    def success(self) -> bool:
        """True when every step has a force inside the cone."""
        return bool(np.all(self.feasible))


def validate_trajectory(delta_zmp, com_position, com_acceleration):
    """Checks and returns (delta (K,2), com (K,3), cdd (K,2)) as float arrays.

    Raises ConfigError naming the field on NaN, wrong shapes, mismatched K or
    a CoM height <= 0.
    """
    delta = require_finite_array("delta_zmp", delta_zmp, (None, 2))
    com = require_finite_array("com_position", com_position, (None, 3))
    cdd = require_finite_array("com_acceleration", com_acceleration, (None, 2))
    K = delta.shape[0]
    if K == 0:
        raise ConfigError("delta_zmp has K=0 steps: at least one step is needed")
    if com.shape[0] != K:
        raise ConfigError(
            f"com_position has K={com.shape[0]} steps but delta_zmp has K={K}"
        )
    if cdd.shape[0] != K:
        raise ConfigError(
            f"com_acceleration has K={cdd.shape[0]} steps but delta_zmp has K={K}"
        )
    if np.any(com[:, 2] <= 0.0):
        raise ConfigError(f"com_position c_z={np.min(com[:, 2])!r} must be > 0 m")
    return delta, com, cdd


def force_line(positions, delta, com, cdd, mass):
    """Eq. 8 per candidate and step: ``f_xy = a f_z + o``.

    Args:
        positions: (N, 3) contact points in m (p_z > 0, already validated).
        delta: (K, 2) m. com: (K, 3) m. cdd: (K, 2) m/s^2. mass: kg.
    Returns:
        (a, o): (N, K, 2) dimensionless and (N, K, 2) in N.
    """
    p_z = positions[:, None, 2:3]
    lever = com[:, 2:3] * cdd / GRAVITY - com[:, :2] - delta  # (K, 2)
    a = (positions[:, None, :2] + lever[None]) / p_z
    o = (mass * GRAVITY) * delta[None] / p_z
    return a, o


def qp1_closed_form(rotations, mu, max_normal_force, a, o, kappa, f_z_cap):
    """QP1 solved exactly per (candidate, step), vectorized.

    Args:
        rotations: (N, 3, 3) R_WS. mu: (N,). max_normal_force: (N,) N.
        a, o: (N, K, 2) from :func:`force_line`. kappa: normal-force weight (> 0).
        f_z_cap: the largest allowed world f_z in N (< m g).
    Returns:
        (f_z (N, K) N, feasible (N, K) bool, step_cost (N, K) N^2 with inf where
        infeasible, surface (N, K, 3) N, lower (N, K) N, upper (N, K) N): f_z is 0
        where infeasible; [lower, upper] is the step's feasible interval of f_z.
    """
    # f_S = R^T (d f_z + e) with d = (a_x, a_y, 1), e = (o_x, o_y, 0).
    Rt = rotations[:, None]  # (N, 1, 3, 3); R[i, j]: world i, surface j
    g = Rt[..., 0, :] * a[..., 0:1] + Rt[..., 1, :] * a[..., 1:2] + Rt[..., 2, :]
    h = Rt[..., 0, :] * o[..., 0:1] + Rt[..., 1, :] * o[..., 1:2]
    gb, gt, gn = g[..., 0], g[..., 1], g[..., 2]
    hb, ht, hn = h[..., 0], h[..., 1], h[..., 2]
    mu_ = mu[:, None]
    # Rows q z <= r: +-f_b - mu f_n <= 0, +-f_t - mu f_n <= 0, f_n <= fmax, -f_n <= 0.
    mgn = mu_ * gn
    mhn = mu_ * hn
    q = np.stack([gb - mgn, -gb - mgn, gt - mgn, -gt - mgn, gn, -gn], axis=-1)
    r = np.stack(
        [mhn - hb, mhn + hb, mhn - ht, mhn + ht, max_normal_force[:, None] - hn, hn], axis=-1
    )
    tiny = 1e-12
    positive = q > tiny
    negative = q < -tiny
    ratio = r / np.where(positive | negative, q, 1.0)
    upper = np.min(np.where(positive, ratio, np.inf), axis=-1)
    upper = np.minimum(upper, f_z_cap)
    lower = np.max(np.where(negative, ratio, -np.inf), axis=-1)
    impossible = np.any(~(positive | negative) & (r < -FEASIBILITY_TOLERANCE_N), axis=-1)
    feasible = (lower <= upper + FEASIBILITY_TOLERANCE_N) & ~impossible
    quadratic = gb * gb + gt * gt + kappa * gn * gn  # >= min(1, kappa) |d|^2 > 0
    linear = gb * hb + gt * ht + kappa * gn * hn
    f_z = np.minimum(np.maximum(-linear / quadratic, lower), upper)
    f_z = np.where(feasible, f_z, 0.0)
    surface = g * f_z[..., None] + h
    surface = np.where(feasible[..., None], surface, 0.0)
    weights = np.array([1.0, 1.0, kappa])
    cost = np.where(feasible, np.einsum("...j,...j,j->...", surface, surface, weights), np.inf)
    return f_z, feasible, cost, surface, lower, upper


def qp1_world_kernel(rows, rhs, normals, a, o, kappa, f_z_cap):
    """QP1 in closed form from precomputed world rows: the fast path (same answer as
    :func:`qp1_closed_form`, fewer array operations).

    The force on the line is ``f = d z + e`` with d = (a_x, a_y, 1) and
    e = (o_x, o_y, 0); the cost ``|f|^2 + (kappa - 1)(n . f)^2`` (that is
    f_b^2 + f_t^2 + kappa f_n^2, since R diag(1, 1, kappa) R^T = I + (kappa - 1) n n^T)
    is ``A z^2 + 2 B z + C``; every row ``P f <= rhs`` is ``(P d) z <= rhs - P e``.

    Args:
        rows: (N, 6, 3), rhs (N, 6) from
            :func:`drake_handmpc.contacts.pyramid_rows_world`; normals (N, 3).
        a, o: (N, K, 2) from :func:`force_line`. kappa: > 0. f_z_cap: N.
    Returns:
        (f_z (N, K), feasible (N, K), cost (N, K) inf where infeasible, lower, upper).
    """
    # Layout (6, N, K), contiguous: reductions over the 6 rows then run over contiguous
    # (N, K) slabs (numpy reduces a short last or middle axis ~10x slower).
    N, K = a.shape[0], a.shape[1]
    d = np.empty((N, 3, K))
    d[:, 0], d[:, 1], d[:, 2] = a[..., 0], a[..., 1], 1.0
    e = np.zeros((N, 3, K))
    e[:, 0], e[:, 1] = o[..., 0], o[..., 1]
    q = np.ascontiguousarray(np.moveaxis(rows @ d, 1, 0))  # (6, N, K)
    r = np.ascontiguousarray(np.moveaxis(rhs[:, :, None] - rows @ e, 1, 0))
    a_x, a_y, o_x, o_y = a[..., 0], a[..., 1], o[..., 0], o[..., 1]
    # Rows with q ~ 0 become q = +tiny: a satisfied row (r >= 0) then bounds nothing,
    # a violated one (r < 0) gives upper = -huge, so the step is infeasible, as it must be.
    tiny = 1e-12
    q[np.abs(q) <= tiny] = tiny
    ratio = r / q
    positive = q > 0.0
    upper = np.minimum(np.where(positive, ratio, np.inf).min(axis=0), f_z_cap)
    lower = np.where(positive, -np.inf, ratio).max(axis=0)
    feasible = lower <= upper + FEASIBILITY_TOLERANCE_N
    n_x, n_y, n_z = (normals[:, i, None] for i in range(3))
    n_d = a_x * n_x + a_y * n_y + n_z  # n . d
    n_e = o_x * n_x + o_y * n_y  # n . e
    extra = kappa - 1.0
    quadratic = a_x * a_x + a_y * a_y + 1.0 + extra * n_d * n_d  # >= min(1, kappa) |d|^2
    linear = a_x * o_x + a_y * o_y + extra * n_d * n_e
    constant = o_x * o_x + o_y * o_y + extra * n_e * n_e
    f_z = np.minimum(np.maximum(-linear / quadratic, lower), upper)
    f_z[~feasible] = 0.0
    cost = (quadratic * f_z + 2.0 * linear) * f_z + constant
    cost[~feasible] = np.inf
    return f_z, feasible, cost, lower, upper


class Qp1ContactForce:
    """The in-contact QP1 for one candidate, set up once and solved every tick.

    The lean path for a 1 kHz loop: no input validation per call (the caller
    holds a validated candidate and a finite plan), one closed-form solve for
    all K steps, and a finiteness check of the output (non-finite steps are
    reported infeasible with zero force).

    Args:
        candidate: the ContactCandidate in contact.
        mass: robot mass in kg. kappa: weight of f_n^2 (> 0).
    """

    def __init__(self, candidate: ContactCandidate, mass: float, kappa: float):
        if not isinstance(candidate, ContactCandidate):
            raise ConfigError(f"candidate={candidate!r} must be a ContactCandidate")
        self._mass = require_positive("mass", mass)
        self._kappa = require_positive("kappa", kappa)
        rows, rhs = pyramid_rows_world(candidate.rotation[None], np.array([candidate.mu]),
                                       np.array([candidate.max_normal_force]))
        # Rows P (6, 3) plus the cap row f_z <= cap: P f <= rhs for f = d z + e.
        self._rows_T = np.ascontiguousarray(np.vstack([rows[0], [0.0, 0.0, 1.0]]).T)  # (3, 7)
        f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * self._mass * GRAVITY
        self._rhs = np.concatenate([rhs[0], [f_z_cap]])
        n = candidate.normal
        self._cost_matrix = np.eye(3) + (self._kappa - 1.0) * np.outer(n, n)
        p = candidate.position
        self._p_xy = p[:2].copy()
        self._inv_p_z = 1.0 / p[2]
        self._offset_gain = self._mass * GRAVITY / p[2]

    def solve(self, delta_zmp, com_position, com_acceleration):
        """Forces (K, 3) in N, feasible (K,), total cost in N^2 (inf if any step fails).

        Args: delta_zmp (K, 2) m, com_position (K, 3) m, com_acceleration (K, 2) m/s^2.
        """
        K = delta_zmp.shape[0]
        d = np.ones((K, 3))
        d[:, :2] = (
            self._p_xy - delta_zmp + com_position[:, 2:3] * com_acceleration / GRAVITY
            - com_position[:, :2]
        ) * self._inv_p_z
        e = np.zeros((K, 3))
        e[:, :2] = self._offset_gain * delta_zmp
        q = d @ self._rows_T  # (K, 7): row coefficients of z
        r = self._rhs - e @ self._rows_T
        # q ~ 0 -> +tiny: see qp1_world_kernel.
        q[np.abs(q) <= 1e-12] = 1e-12
        ratio = r / q
        positive = q > 0.0
        upper = np.where(positive, ratio, np.inf).min(axis=1)
        lower = np.where(positive, -np.inf, ratio).max(axis=1)
        feasible = lower <= upper + FEASIBILITY_TOLERANCE_N
        dQ = d @ self._cost_matrix
        z = -(dQ * e).sum(axis=1) / (dQ * d).sum(axis=1)
        z = np.minimum(np.maximum(z, lower), upper)
        forces = d * z[:, None] + e
        if not feasible.all():
            forces[~feasible] = 0.0
        if not np.isfinite(forces).all():  # never emit NaN
            finite = np.isfinite(forces).all(axis=1)
            feasible = feasible & finite
            forces[~finite] = 0.0
        if not feasible.all():
            return forces, feasible, float("inf")
        return forces, feasible, float(np.einsum("kj,jl,kl->", forces, self._cost_matrix,
                                                 forces))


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


# --- public entry point -----------------------------------------------------------------------


def solve_contact_force(
    candidate: ContactCandidate,
    delta_zmp,
    com_position,
    com_acceleration,
    *,
    mass: float,
    kappa: float,
    formulation: str = "qp1",
    zmp_slack_bound: float = 0.02,
    qp2_method: str = "daqp",
) -> ContactForceResult:
    """The optimal hand force at one candidate for every step of a Delta Z trajectory.

    Args:
        candidate: the contact point, frame, friction and force limit.
        delta_zmp: (K, 2) requested ZMP shift Delta Z in m.
        com_position: (K, 3) planned CoM c in m (c_z > 0).
        com_acceleration: (K, 2) planned horizontal CoM acceleration in m/s^2.
        mass: robot mass in kg.
        kappa: weight of f_n^2 in the cost (> 0, dimensionless).
        formulation: "qp1" (exact shift) or "qp2" (slack box |S_z| <= bound).
        zmp_slack_bound: s in m (>= 0), QP2 only.
        qp2_method: "daqp" (the literal 5-variable McCormick QP per step) or
            "enumerate" (the exact force-space solver; no S_z from a solver,
            s_z is then the exact slack S*).
    Returns:
        :class:`ContactForceResult`.
    """
    if not isinstance(candidate, ContactCandidate):
        raise ConfigError(f"candidate={candidate!r} must be a ContactCandidate")
    delta, com, cdd = validate_trajectory(delta_zmp, com_position, com_acceleration)
    mass = require_positive("mass", mass)
    kappa = require_positive("kappa", kappa)
    if formulation not in FORMULATIONS:
        raise ConfigError(f"formulation={formulation!r} must be one of {FORMULATIONS}")
    slack = require_nonnegative("zmp_slack_bound", zmp_slack_bound)
    if qp2_method not in QP2_METHODS:
        raise ConfigError(f"qp2_method={qp2_method!r} must be one of {QP2_METHODS}")
    K = delta.shape[0]
    f_z_cap = (1.0 - FOOT_LOAD_MARGIN) * mass * GRAVITY
    positions = candidate.position[None]
    rotations = candidate.rotation[None]
    a, o = force_line(positions, delta, com, cdd, mass)
    relaxation = 0.0
    if formulation == "qp1":
        f_z, feasible, *_ = qp1_closed_form(
            rotations, np.array([candidate.mu]), np.array([candidate.max_normal_force]),
            a, o, kappa, f_z_cap,
        )
        f_z, feasible = f_z[0], feasible[0]
        forces = np.concatenate([a[0] * f_z[:, None] + o[0], f_z[:, None]], axis=1)
        forces = np.where(feasible[:, None], forces, 0.0)
        s_z = np.zeros((K, 2))
        status = ("closed_form",) * K
    elif qp2_method == "daqp":
        forces, s_z, feasible, relaxation, status = _solve_qp2_daqp(
            candidate, a[0], o[0], mass, kappa, slack, f_z_cap
        )
    else:
        forces, feasible, _, s_z = solve_qp2_force_space(
            np.broadcast_to(candidate.rotation, (K, 3, 3)), np.full(K, candidate.mu),
            np.full(K, candidate.max_normal_force), a[0], o[0],
            np.full(K, candidate.position[2]), mass, kappa, slack, f_z_cap,
        )
        status = ("enumerate",) * K
    return _finish(formulation, candidate, forces, s_z, feasible, kappa, mass, com, cdd,
                   relaxation, status)


def _finish(formulation, candidate, forces, s_z, feasible, kappa, mass, com, cdd, relaxation,
            status) -> ContactForceResult:
    if not np.all(np.isfinite(forces)):  # never emit NaN: drop the step instead
        bad = ~np.all(np.isfinite(forces), axis=1)
        feasible = feasible & ~bad
        forces = np.where(bad[:, None], 0.0, forces)
        s_z = np.where(bad[:, None], 0.0, s_z)
    surface = forces @ candidate.rotation
    weights = np.array([1.0, 1.0, kappa])
    step_costs = np.where(feasible, (surface * surface) @ weights, np.inf)
    feasible_cost = float(np.sum(step_costs[feasible]))
    cost = feasible_cost if np.all(feasible) else float("inf")
    # Eq. 7 on the returned forces (f_z <= cap < m g, so the denominator is positive).
    mg = mass * GRAVITY
    lever = com[:, :2] - com[:, 2:3] * cdd / GRAVITY - candidate.position[:2]
    zmp_shift = (candidate.position[2] * forces[:, :2] + lever * forces[:, 2:3]) / (
        mg - forces[:, 2:3]
    )
    return ContactForceResult(
        formulation=formulation,
        forces=forces,
        surface_forces=surface,
        s_z=s_z,
        zmp_shift=zmp_shift,
        feasible=feasible,
        step_costs=step_costs,
        cost=cost,
        feasible_cost=feasible_cost,
        relaxation_force_error_n=float(relaxation),
        solver_status=tuple(status),
    )
