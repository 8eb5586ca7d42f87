"""QP1, the exact ZMP shift: eq. 8 makes the force affine in f_z, so each step is a 1-D
convex quadratic clamped to an interval (see :mod:`drake_handmpc.contact_force`)."""

from __future__ import annotations

import numpy as np

from drake_handmpc.contact_force.common import (
    FEASIBILITY_TOLERANCE_N,
    FOOT_LOAD_MARGIN,
)
from drake_handmpc.core.contacts import ContactCandidate, pyramid_rows_world
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.core.validation import require_positive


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
            :func:`drake_handmpc.core.contacts.pyramid_rows_world`; normals (N, 3).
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
