"""The linear inverted pendulum (LIPM) with CoM jerk input and the paper's ZMP maps.

Conventions (pinned by the tests): world frame W with z up, gravity
-z, ground at z = 0. ``f`` is the force the environment applies ON the robot at
the hand point ``p`` (world). All lengths in metres, forces in newtons, masses
in kilograms, times in seconds.

Every ZMP map is vectorized: arguments broadcast over leading dimensions, the
last dimension holds the x, y (or x, y, z) components.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_positive, require_positive_int

GRAVITY = 9.81
"""Gravitational acceleration in m/s^2."""


def discrete_lipm(period: float) -> tuple[np.ndarray, np.ndarray]:
    """One axis of the LIPM discretized with piecewise-constant jerk.

    State ``x = [c, c_dot, c_ddot]`` (m, m/s, m/s^2), input the jerk (m/s^3)
    held over ``period`` seconds: ``x_{k+1} = A x_k + B u_k``.

    Returns:
        (A, B): a (3, 3) and a (3,) array.
    """
    T = require_positive("period", period)
    A = np.array([[1.0, T, T * T / 2.0], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([T**3 / 6.0, T * T / 2.0, T])
    return A, B


@dataclass(frozen=True)
class PredictionMatrices:
    """Horizon prediction of one axis: ``Y = Y_state @ x0 + Y_jerk @ U``.

    ``U`` (N,) is the jerk sequence u_0 .. u_{N-1}; rows k = 0 .. N-1 of each
    matrix predict the quantity at step k + 1 (after applying u_0 .. u_k).
    ``zmp_*`` is the LIPM ZMP ``c - (h / g) c_ddot`` (paper eq. 4).
    """

    position_state: np.ndarray  # (N, 3)
    position_jerk: np.ndarray  # (N, N)
    velocity_state: np.ndarray  # (N, 3)
    velocity_jerk: np.ndarray  # (N, N)
    acceleration_state: np.ndarray  # (N, 3)
    acceleration_jerk: np.ndarray  # (N, N)
    zmp_state: np.ndarray  # (N, 3)
    zmp_jerk: np.ndarray  # (N, N)


def prediction_matrices(period: float, horizon_steps: int, com_height: float) -> PredictionMatrices:
    """Builds the LIPM horizon prediction matrices (Herdt et al. 2010, Sec. 3).

    Args:
        period: MPC step T in seconds.
        horizon_steps: number of steps N.
        com_height: constant CoM height h in metres.
    """
    T = require_positive("period", period)
    N = require_positive_int("horizon_steps", horizon_steps)
    h = require_positive("com_height", com_height)
    A, B = discrete_lipm(T)
    state = np.zeros((N, 3, 3))
    jerk = np.zeros((N, 3, N))
    power = np.eye(3)
    # x_{k+1} = A^{k+1} x0 + sum_{j<=k} A^{k-j} B u_j
    impulse = [B]
    for _ in range(N - 1):
        impulse.append(A @ impulse[-1])
    for k in range(N):
        power = A @ power
        state[k] = power
        for j in range(k + 1):
            jerk[k, :, j] = impulse[k - j]
    zmp_state = state[:, 0, :] - (h / GRAVITY) * state[:, 2, :]
    zmp_jerk = jerk[:, 0, :] - (h / GRAVITY) * jerk[:, 2, :]
    return PredictionMatrices(
        position_state=state[:, 0, :].copy(),
        position_jerk=jerk[:, 0, :].copy(),
        velocity_state=state[:, 1, :].copy(),
        velocity_jerk=jerk[:, 1, :].copy(),
        acceleration_state=state[:, 2, :].copy(),
        acceleration_jerk=jerk[:, 2, :].copy(),
        zmp_state=zmp_state,
        zmp_jerk=zmp_jerk,
    )


def zmp_lipm(com_xy, com_z, com_acceleration_xy, gravity: float = GRAVITY) -> np.ndarray:
    """Paper eq. 4: ``Z_lipm = c_xy - c_z cdd_xy / g``.

    Args:
        com_xy: (..., 2) CoM horizontal position in m.
        com_z: (...) CoM height in m.
        com_acceleration_xy: (..., 2) CoM horizontal acceleration in m/s^2.
    Returns:
        (..., 2) ZMP in m.
    """
    c_xy = np.asarray(com_xy, dtype=float)
    c_z = np.asarray(com_z, dtype=float)[..., None]
    cdd_xy = np.asarray(com_acceleration_xy, dtype=float)
    return c_xy - c_z * cdd_xy / gravity


def _hand_arguments(mass, com_position, com_acceleration_xy, hand_point, hand_force):
    """The eq. 3 / eq. 7 arguments as float arrays and ``m g - f_z``, checked to be > 0."""
    c = np.asarray(com_position, dtype=float)
    cdd = np.asarray(com_acceleration_xy, dtype=float)
    p = np.asarray(hand_point, dtype=float)
    f = np.asarray(hand_force, dtype=float)
    denominator = np.asarray(mass, dtype=float) * GRAVITY - f[..., 2]
    if np.any(denominator <= 0.0):
        raise ConfigError(
            f"hand_force f_z={np.max(f[..., 2])!r} leaves m g - f_z <= 0: the feet carry no load"
        )
    return c, cdd, p, f, denominator


def zmp_hand(mass, com_position, com_acceleration_xy, hand_point, hand_force) -> np.ndarray:
    """Paper eq. 3, the ZMP of the foot forces with a hand force ``f`` at ``p``.

    ``Z_hand = (m g c_xy - m c_z cdd_xy + p_z f_xy - p_xy f_z) / (m g - f_z)``.

    Args:
        mass: robot mass m in kg.
        com_position: (..., 3) CoM c in m.
        com_acceleration_xy: (..., 2) horizontal CoM acceleration in m/s^2.
        hand_point: (..., 3) hand contact point p in m.
        hand_force: (..., 3) force on the robot at p, in N.
    Returns:
        (..., 2) ZMP in m. Raises ConfigError where ``m g - f_z <= 0`` (the
        feet would carry no weight and the ZMP is undefined).
    """
    c, cdd, p, f, denominator = _hand_arguments(
        mass, com_position, com_acceleration_xy, hand_point, hand_force
    )
    m = np.asarray(mass, dtype=float)[..., None]
    numerator = (
        m * GRAVITY * c[..., :2]
        - m * c[..., 2:3] * cdd
        + p[..., 2:3] * f[..., :2]
        - p[..., :2] * f[..., 2:3]
    )
    return numerator / denominator[..., None]


def delta_zmp(mass, com_position, com_acceleration_xy, hand_point, hand_force) -> np.ndarray:
    """Paper eq. 7, the ZMP shift ``Z_hand - Z_lipm`` a hand force causes.

    ``Delta Z = (p_z f_xy + (c_xy - c_z cdd_xy / g - p_xy) f_z) / (m g - f_z)``.

    Same arguments and units as :func:`zmp_hand`; returns (..., 2) in m.
    """
    c, cdd, p, f, denominator = _hand_arguments(
        mass, com_position, com_acceleration_xy, hand_point, hand_force
    )
    lever = c[..., :2] - c[..., 2:3] * cdd / GRAVITY - p[..., :2]
    numerator = p[..., 2:3] * f[..., :2] + lever * f[..., 2:3]
    return numerator / denominator[..., None]


def hand_force_line(mass, com_position, com_acceleration_xy, hand_point, delta):
    """Paper eq. 8 as a line: the hand forces that shift the ZMP by ``delta``.

    ``f_xy = slope * f_z + offset`` with
    ``slope = (p_xy + c_z cdd_xy / g - c_xy - delta) / p_z`` and
    ``offset = m g delta / p_z``.

    Args:
        mass: kg. com_position: (..., 3) m. com_acceleration_xy: (..., 2) m/s^2.
        hand_point: (..., 3) m, with p_z > 0. delta: (..., 2) desired shift in m.
    Returns:
        (slope, offset): (..., 2) dimensionless and (..., 2) in N.
    """
    c = np.asarray(com_position, dtype=float)
    cdd = np.asarray(com_acceleration_xy, dtype=float)
    p = np.asarray(hand_point, dtype=float)
    dz = np.asarray(delta, dtype=float)
    p_z = p[..., 2:3]
    if np.any(~(p_z > 0.0)):
        raise ConfigError(f"hand_point p_z={np.min(p_z)!r} must be > 0 (above the ground)")
    slope = (p[..., :2] + c[..., 2:3] * cdd / GRAVITY - c[..., :2] - dz) / p_z
    offset = np.asarray(mass, dtype=float)[..., None] * GRAVITY * dz / p_z
    return slope, offset


def hand_force_from_delta_zmp(
    mass, com_position, com_acceleration_xy, hand_point, delta, normal_force_z
) -> np.ndarray:
    """Paper eq. 8: the full hand force (..., 3) for a chosen vertical component ``f_z``.

    Args as :func:`hand_force_line`, plus ``normal_force_z`` (...) the world-z
    component of the force in N, with ``m g - f_z > 0``.
    """
    f_z = np.asarray(normal_force_z, dtype=float)
    if np.any(np.asarray(mass, dtype=float) * GRAVITY - f_z <= 0.0):
        raise ConfigError(f"normal_force_z={np.max(f_z)!r} leaves m g - f_z <= 0")
    slope, offset = hand_force_line(mass, com_position, com_acceleration_xy, hand_point, delta)
    f_xy = slope * f_z[..., None] + offset
    return np.concatenate([f_xy, f_z[..., None]], axis=-1)
