"""LIPM math against independent computations (Newton-Euler by hand, simulation)."""

import numpy as np
import pytest

from drake_handmpc import ConfigError
from drake_handmpc.core import lipm
from drake_handmpc.core.lipm import GRAVITY

MASS = 62.5  # kg, the paper's robot


def _random_cases(rng, count):
    com = np.column_stack(
        [rng.uniform(-0.3, 0.3, count), rng.uniform(-0.3, 0.3, count), rng.uniform(0.6, 0.9, count)]
    )
    com_acceleration = rng.uniform(-3.0, 3.0, (count, 2))
    hand_point = np.column_stack(
        [rng.uniform(-1.0, 1.0, count), rng.uniform(-1.0, 1.0, count), rng.uniform(0.5, 1.5, count)]
    )
    # |f_z| <= 200 N keeps m g - f_z >= 613 - 200 > 0.
    hand_force = rng.uniform(-200.0, 200.0, (count, 3))
    return com, com_acceleration, hand_point, hand_force


def _foot_cop_newton_euler(com, com_acceleration, hand_point, hand_force):
    """Centre of pressure of the foot forces from m(cdd + g) = f + F, c x m(cdd + g) = p x f + M."""
    gravity_and_acceleration = np.column_stack(
        [com_acceleration, np.full(len(com), GRAVITY)]
    )  # cdd_z = 0 (LIPM)
    total = MASS * gravity_and_acceleration
    foot_force = total - hand_force
    foot_moment = np.cross(com, total) - np.cross(hand_point, hand_force)
    # Foot forces act at z = 0: M_x = sum s_y f_z, M_y = -sum s_x f_z.
    cop_x = -foot_moment[:, 1] / foot_force[:, 2]
    cop_y = foot_moment[:, 0] / foot_force[:, 2]
    return np.column_stack([cop_x, cop_y])


def test_zmp_hand_is_newton_euler_foot_cop():
    rng = np.random.default_rng(2018)
    com, cdd, p, f = _random_cases(rng, 500)
    expected = _foot_cop_newton_euler(com, cdd, p, f)
    actual = lipm.zmp_hand(MASS, com, cdd, p, f)
    # Both are exact closed forms in float64; 1e-9 m is far below any physical scale.
    np.testing.assert_allclose(actual, expected, atol=1e-9, rtol=0)


def test_foot_cop_from_explicit_corner_forces():
    # A second, explicit construction: find vertical forces at the four corners of a large
    # sole (z = 0) that balance Newton's z row and Euler's x, y rows, then take the CoP as
    # the force-weighted mean of the corners. Minimum-norm solution of a 3 x 4 system.
    rng = np.random.default_rng(7)
    com, cdd, p, f = _random_cases(rng, 50)
    corners = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])  # m
    total = MASS * np.column_stack([cdd, np.full(len(com), GRAVITY)])
    moment = np.cross(com, total) - np.cross(p, f)  # foot moment about the origin
    foot_fz = total[:, 2] - f[:, 2]
    # Rows: sum f_i = F_z; sum y_i f_i = M_x; -sum x_i f_i = M_y.
    A = np.vstack([np.ones(4), corners[:, 1], -corners[:, 0]])
    for k in range(len(com)):
        b = np.array([foot_fz[k], moment[k, 0], moment[k, 1]])
        corner_fz = np.linalg.lstsq(A, b, rcond=None)[0]
        np.testing.assert_allclose(A @ corner_fz, b, rtol=0, atol=1e-8)  # exactly balanced
        cop = corner_fz @ corners / np.sum(corner_fz)
        np.testing.assert_allclose(
            lipm.zmp_hand(MASS, com[k], cdd[k], p[k], f[k]), cop, atol=1e-9
        )


def test_zero_hand_force_gives_lipm_zmp():
    rng = np.random.default_rng(3)
    com, cdd, p, _ = _random_cases(rng, 100)
    zero = np.zeros((100, 3))
    expected = lipm.zmp_lipm(com[:, :2], com[:, 2], cdd)
    np.testing.assert_allclose(lipm.zmp_hand(MASS, com, cdd, p, zero), expected, atol=1e-12)
    np.testing.assert_allclose(lipm.delta_zmp(MASS, com, cdd, p, zero), 0.0, atol=1e-15)


def test_delta_is_difference_of_zmps():
    rng = np.random.default_rng(4)
    com, cdd, p, f = _random_cases(rng, 200)
    expected = lipm.zmp_hand(MASS, com, cdd, p, f) - lipm.zmp_lipm(com[:, :2], com[:, 2], cdd)
    np.testing.assert_allclose(lipm.delta_zmp(MASS, com, cdd, p, f), expected, atol=1e-12)


def test_eq8_inverts_eq7():
    rng = np.random.default_rng(5)
    com, cdd, p, f = _random_cases(rng, 300)
    desired = rng.uniform(-0.05, 0.05, (300, 2))
    f_z = rng.uniform(-100.0, 150.0, 300)
    force = lipm.hand_force_from_delta_zmp(MASS, com, cdd, p, desired, f_z)
    np.testing.assert_allclose(force[:, 2], f_z)
    np.testing.assert_allclose(lipm.delta_zmp(MASS, com, cdd, p, force), desired, atol=1e-12)
    # And the other way: the forward map of a random force, inverted, gives the force back.
    shift = lipm.delta_zmp(MASS, com, cdd, p, f)
    np.testing.assert_allclose(
        lipm.hand_force_from_delta_zmp(MASS, com, cdd, p, shift, f[:, 2]), f, atol=1e-9
    )


def test_inverse_rejects_bad_geometry():
    with pytest.raises(ConfigError, match="p_z"):
        lipm.hand_force_line(MASS, [0, 0, 0.78], [0, 0], [0.5, 0, 0.0], [0.01, 0])
    with pytest.raises(ConfigError, match="m g - f_z"):
        lipm.zmp_hand(MASS, [0, 0, 0.78], [0, 0], [0.5, 0, 1.0], [0, 0, MASS * GRAVITY + 1])
    with pytest.raises(ConfigError, match="period"):
        lipm.discrete_lipm(0.0)
    with pytest.raises(ConfigError, match="horizon_steps"):
        lipm.prediction_matrices(0.1, 0, 0.78)
    with pytest.raises(ConfigError, match="com_height"):
        lipm.prediction_matrices(0.1, 16, float("nan"))


def test_prediction_matrices_match_simulation():
    T, N, h = 0.1, 16, 0.78
    rng = np.random.default_rng(11)
    x0 = rng.normal(size=3)
    jerk = rng.normal(size=N)
    A, B = lipm.discrete_lipm(T)
    states = []
    x = x0.copy()
    for u in jerk:
        x = A @ x + B * u
        states.append(x.copy())
    states = np.array(states)
    P = lipm.prediction_matrices(T, N, h)
    np.testing.assert_allclose(
        P.position_state @ x0 + P.position_jerk @ jerk, states[:, 0], atol=1e-12
    )
    np.testing.assert_allclose(
        P.velocity_state @ x0 + P.velocity_jerk @ jerk, states[:, 1], atol=1e-12
    )
    np.testing.assert_allclose(
        P.acceleration_state @ x0 + P.acceleration_jerk @ jerk, states[:, 2], atol=1e-12
    )
    zmp = states[:, 0] - h / GRAVITY * states[:, 2]
    np.testing.assert_allclose(P.zmp_state @ x0 + P.zmp_jerk @ jerk, zmp, atol=1e-12)


def test_discrete_lipm_matches_continuous_integration():
    # Constant jerk j over T from (c, cd, cdd): c(T) = c + cd T + cdd T^2/2 + j T^3/6.
    A, B = lipm.discrete_lipm(0.05)
    x = np.array([0.1, -0.2, 0.3])
    j = 1.7
    T = 0.05
    expected = np.array([
        x[0] + x[1] * T + x[2] * T**2 / 2 + j * T**3 / 6,
        x[1] + x[2] * T + j * T**2 / 2,
        x[2] + j * T,
    ])
    np.testing.assert_allclose(A @ x + B * j, expected, atol=1e-15)
