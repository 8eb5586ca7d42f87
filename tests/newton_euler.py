"""Newton-Euler of a point-mass robot, written out for the tests without the package's maps.

The robot is a point mass ``m`` at ``c`` (world, z up, gravity ``-g e_z``, ground z = 0)
with acceleration ``a``. External forces: gravity at ``c``; the hand force ``f`` (on the
robot) at ``p``; a push ``F`` at ``c``; and the feet's force ``F_feet`` at their centre of
pressure ``Z`` on the ground, with no horizontal moment about ``Z``:

- linear momentum: ``m a = m g_vec + F_feet + f + F``;
- angular momentum about the CoM is zero for a point mass, so the moments about ``c``
  vanish: ``[(Z - c) x F_feet + (p - c) x f]_xy = 0`` (the feet may add a vertical moment).

Each balance is affine in the unknowns (Z, or the horizontal acceleration): it is evaluated
with ``np.cross`` at the origin and at unit vectors and solved as a 2x2 linear system, so no
rearranged closed form (the package's eqs. 3, 7, 8) enters.
"""

from __future__ import annotations

import numpy as np

G = 9.81  # m/s^2, the value the package states for g


def _solve_affine(residual):
    """The (2,) x with residual(x) = 0 for an affine residual R^2 -> R^2."""
    b = residual(np.zeros(2))
    A = np.column_stack([residual(np.eye(2)[i]) - b for i in range(2)])
    return np.linalg.solve(A, -b)


def _vec3(value, default=(0.0, 0.0, 0.0)):
    return np.asarray(default if value is None else value, dtype=float).reshape(3)


def foot_cop(mass, com, acceleration_xy, hand_point=None, hand_force=None, push=None):
    """(2,) the feet's centre of pressure Z (m) that gives the CoM acceleration (a_z = 0)."""
    c = _vec3(com)
    a = np.array([*np.asarray(acceleration_xy, dtype=float)[:2], 0.0])
    p, f, F = _vec3(hand_point, (0.0, 0.0, 1.0)), _vec3(hand_force), _vec3(push)
    feet = mass * a - mass * np.array([0.0, 0.0, -G]) - f - F

    def moment(z_xy):
        return (np.cross(np.array([*z_xy, 0.0]) - c, feet) + np.cross(p - c, f))[:2]

    return _solve_affine(moment)


def zmp_shift(mass, com, acceleration_xy, hand_point, hand_force):
    """(2,) how far the hand force moves the feet's CoP for the same motion, m."""
    return (foot_cop(mass, com, acceleration_xy, hand_point, hand_force)
            - foot_cop(mass, com, acceleration_xy))


def com_acceleration(mass, com, cop_xy, hand_point=None, hand_force=None, push=None):
    """(2,) horizontal CoM acceleration (m/s^2) with the feet's CoP at ``cop_xy`` (a_z = 0)."""
    c = _vec3(com)
    z = np.array([*np.asarray(cop_xy, dtype=float)[:2], 0.0])
    p, f, F = _vec3(hand_point, (0.0, 0.0, 1.0)), _vec3(hand_force), _vec3(push)

    def moment(a_xy):
        feet = mass * np.array([*a_xy, 0.0]) - mass * np.array([0.0, 0.0, -G]) - f - F
        return (np.cross(z - c, feet) + np.cross(p - c, f))[:2]

    return _solve_affine(moment)


def zmp_moment_rows(mass, com, acceleration_xy, hand_point, delta):
    """The moment balance about the ground with the ZMP at Z_lipm + ``delta``, linear in f.

    Moments about the world origin: Z x F_feet = c x m (a - g) - p x f =: M(f), with
    F_feet_z = m g - f_z and Z = (Z_x, Z_y, 0), so Z_y F_z = M_x(f) and -Z_x F_z = M_y(f).
    Returns ``target`` (2,) = (Z_y, Z_x) of the target ZMP, ``rows`` (2, 3) and
    ``constants`` (2,) with (M_x, -M_y)(f) = rows @ f + constants: the force puts the ZMP
    at the target iff rows @ f + constants = target (m g - f_z).
    """
    c, p = _vec3(com), _vec3(hand_point)
    a = np.array([*np.asarray(acceleration_xy, dtype=float)[:2], 0.0])
    inertial = np.cross(c, mass * (a - np.array([0.0, 0.0, -G])))
    hand = np.column_stack([-np.cross(p, e) for e in np.eye(3)])  # f -> -p x f
    flip = np.array([1.0, -1.0])
    target = foot_cop(mass, c, a[:2]) + np.asarray(delta, dtype=float)
    return target[::-1], flip[:, None] * hand[:2], flip * inertial[:2]


def pyramid_rows(R, mu, f_max):
    """A f <= b (6 rows) for |f_b|, |f_t| <= mu f_n, 0 <= f_n <= f_max, R = [b t n]."""
    R = np.asarray(R, dtype=float)
    b_, t_, n_ = R[:, 0], R[:, 1], R[:, 2]
    A = np.array([b_ - mu * n_, -b_ - mu * n_, t_ - mu * n_, -t_ - mu * n_, -n_, n_])
    return A, np.array([0.0, 0.0, 0.0, 0.0, 0.0, f_max])


def force_cost(forces, R, kappa):
    """The contact-force QPs' cost f_b^2 + f_t^2 + kappa f_n^2 (QP1 and QP2 alike) of
    world forces (3,) or (N, 3), N^2: the force in the candidate's frame (columns of
    ``R``: binormal, tangent, normal)."""
    surface = np.asarray(forces, dtype=float) @ np.asarray(R, dtype=float)
    return surface[..., 0] ** 2 + surface[..., 1] ** 2 + kappa * surface[..., 2] ** 2


def brute_force_qp1(mass, com, acceleration_xy, hand_point, delta, R, mu, f_max, kappa, cap,
                    samples=20001):
    """QP1 by search: the cheapest pyramid force whose ZMP is exactly Z_lipm + ``delta``.

    With the ZMP fixed, :func:`zmp_moment_rows` is two linear equations in f: a line
    parametrized by f_z. A ``samples``-point f_z grid over every f_z the pyramid allows,
    zoomed twice by 200x around the best sample (the cost is convex on the line), cost
    f_b^2 + f_t^2 + kappa f_n^2. Returns (min cost in N^2 or inf, the force (3,) or None).
    """
    target, rows, constants = zmp_moment_rows(mass, com, acceleration_xy, hand_point, delta)
    weight = mass * G
    A_cone, b_cone = pyramid_rows(R, mu, f_max)

    def evaluate(f_z):
        # rows_xy f_xy = target (m g - f_z) - constants - rows_z f_z
        rhs = (target[:, None] * (weight - f_z)[None] - constants[:, None]
               - rows[:, 2:3] * f_z[None])
        forces = np.column_stack([np.linalg.solve(rows[:, :2], rhs).T, f_z])
        inside = np.all(forces @ A_cone.T <= b_cone + 1e-12, axis=1) & (f_z <= cap)
        return np.where(inside, force_cost(forces, R, kappa), np.inf), forces

    limit = f_max * (1.0 + 2.0 * mu)  # |f_z| <= |f_n| + |f_b| + |f_t|
    # f_z = 0 itself: with no shift asked, f = 0 (the pyramid's apex) may be the only force.
    grid = np.union1d(np.linspace(-limit, min(limit, cap), samples), [0.0])
    for _ in range(3):
        cost, forces = evaluate(grid)
        best = int(np.argmin(cost))
        if not np.isfinite(cost[best]):
            return np.inf, None
        step = (grid[-1] - grid[0]) / (grid.size - 1)
        grid = np.linspace(grid[best] - 2 * step, grid[best] + 2 * step, 801)
    return float(cost[best]), forces[best]
