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
