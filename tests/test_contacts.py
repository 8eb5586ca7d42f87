"""Contact candidates: validation, friction pyramid, reach helpers vs direct computations."""

import numpy as np
import pytest
from pydrake.common import RandomGenerator
from pydrake.math import RollPitchYaw, UniformlyRandomRotationMatrix

from drake_handmpc import ConfigError
from drake_handmpc.core.contacts import (
    ContactCandidate,
    friction_pyramid,
    reach_steps,
    reachable_mask,
    rotation_from_normal,
    stack_candidates,
    time_to_reach,
    wall_candidates,
)

WALL_R = rotation_from_normal((-1.0, 0.0, 0.0))  # wall at +x facing the robot


def _candidate(**overrides):
    arguments = dict(position=(0.5, 0.0, 1.0), rotation=WALL_R, mu=0.7, max_normal_force=200.0)
    arguments.update(overrides)
    return ContactCandidate(**arguments)


def test_valid_candidate_is_immutable_and_normalized():
    candidate = _candidate(name="wall")
    np.testing.assert_allclose(candidate.normal, [-1.0, 0.0, 0.0], atol=1e-15)
    with pytest.raises(AttributeError):
        candidate.mu = 2.0
    with pytest.raises(ValueError):
        candidate.position[0] = 3.0  # read-only array


@pytest.mark.parametrize(
    "overrides, field",
    [
        (dict(position=(0.5, np.nan, 1.0)), "position"),
        (dict(position=(0.5, 0.0, 0.0)), "p_z"),
        (dict(position=(0.5, 0.0, -0.2)), "p_z"),
        (dict(position=(0.5, 0.0)), "position"),
        (dict(rotation=np.full((3, 3), np.nan)), "rotation"),
        (dict(rotation=2.0 * WALL_R), "rotation"),  # orthogonal columns, not unit
        (dict(rotation=WALL_R @ np.diag([1.0, 1.0, -1.0])), "rotation"),  # det = -1
        (dict(rotation=np.column_stack([WALL_R[:, :2], np.zeros(3)])), "rotation"),  # zero normal
        (dict(rotation=WALL_R + 1e-4), "rotation"),  # off by more than the 1e-6 tolerance
        (dict(mu=0.0), "mu"),
        (dict(mu=-0.3), "mu"),
        (dict(mu=np.nan), "mu"),
        (dict(max_normal_force=0.0), "max_normal_force"),
        (dict(max_normal_force=-10.0), "max_normal_force"),
        (dict(max_normal_force=np.inf), "max_normal_force"),
    ],
)
def test_bad_candidate_raises_config_error_naming_field(overrides, field):
    with pytest.raises(ConfigError, match=field):
        _candidate(**overrides)


@pytest.mark.parametrize("normal", [(0.0, 0.0, 0.0), (np.nan, 0.0, 1.0)])
def test_from_normal_rejects_zero_or_nan_normal(normal):
    with pytest.raises(ConfigError, match="normal"):
        ContactCandidate.from_normal((0.5, 0.0, 1.0), normal, 0.5, 100.0)


def test_rotation_tolerance_accepts_rounded_rotation():
    # Seven significant digits leave |R^T R - I| ~ 1e-7 < 1e-6: accepted.
    R = np.round(RollPitchYaw([0.3, -0.2, 1.1]).ToRotationMatrix().matrix(), 7)
    _candidate(rotation=R)


def test_rotation_from_normal_is_a_frame_with_that_normal():
    rng = np.random.default_rng(11)
    for normal in rng.normal(size=(50, 3)):
        R = rotation_from_normal(normal)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(R[:, 2], normal / np.linalg.norm(normal), atol=1e-12)


def test_friction_pyramid_rows_match_the_cone_inequalities():
    rng = np.random.default_rng(3)
    mu, f_max = 0.6, 150.0
    A, b = friction_pyramid(mu, f_max)
    forces = rng.uniform(-200.0, 200.0, (5000, 3))
    by_rows = np.all(forces @ A.T <= b, axis=1)
    f_b, f_t, f_n = forces.T
    direct = (np.abs(f_b) <= mu * f_n) & (np.abs(f_t) <= mu * f_n) & (f_n >= 0) & (f_n <= f_max)
    np.testing.assert_array_equal(by_rows, direct)
    assert 0 < direct.sum() < len(direct)  # the sample hits both sides


def test_world_pyramid_and_cone_violation_agree_with_surface_frame():
    rng = np.random.default_rng(4)
    R = UniformlyRandomRotationMatrix(RandomGenerator(4)).matrix()
    candidate = _candidate(rotation=R, mu=0.4)
    forces_W = rng.uniform(-100.0, 100.0, (2000, 3))
    A_W, b = candidate.friction_pyramid_world()
    A, _ = candidate.friction_pyramid()
    surface = forces_W @ R  # row-wise R^T f
    np.testing.assert_allclose(forces_W @ A_W.T, surface @ A.T, atol=1e-10)
    np.testing.assert_allclose(candidate.cone_violation(forces_W), np.max(surface @ A.T - b, 1),
                               atol=1e-10)


def test_vertical_force_range_matches_dense_sampling_of_the_pyramid():
    rng = np.random.default_rng(5)
    for seed in range(20):
        R = UniformlyRandomRotationMatrix(RandomGenerator(seed)).matrix()
        candidate = _candidate(rotation=R, mu=rng.uniform(0.1, 1.0), max_normal_force=120.0)
        lo, hi = candidate.vertical_force_range()
        # Points of the pyramid: f_n in [0, fmax], f_b, f_t in [-mu f_n, mu f_n].
        f_n = rng.uniform(0.0, 1.0, 20000) ** 0.3 * candidate.max_normal_force
        f_b = rng.uniform(-1.0, 1.0, f_n.size) * candidate.mu * f_n
        f_t = rng.uniform(-1.0, 1.0, f_n.size) * candidate.mu * f_n
        corners = np.array(
            [[sb * candidate.mu, st * candidate.mu, 1.0] for sb in (-1, 1) for st in (-1, 1)]
        ) * candidate.max_normal_force
        surface = np.vstack([np.column_stack([f_b, f_t, f_n]), corners, np.zeros(3)])
        f_z = surface @ R[2]
        # The corners are in the sample, so the extremes are hit up to rounding.
        assert np.min(f_z) == pytest.approx(lo, abs=1e-9)
        assert np.max(f_z) == pytest.approx(hi, abs=1e-9)


def test_stack_and_reach_helpers():
    candidates = wall_candidates(0.6, heights=[0.9, 1.3], lateral=[-0.4, 0.0, 0.4], mu=0.8,
                                 max_normal_force=200.0)
    arrays = stack_candidates(candidates)
    assert len(arrays) == 6 and stack_candidates(arrays) is arrays
    shoulder = np.array([0.0, 0.2, 1.3])
    distances = np.linalg.norm(arrays.positions - shoulder, axis=1)
    np.testing.assert_array_equal(reachable_mask(candidates, shoulder, 0.7), distances <= 0.7)
    hand = np.array([0.1, 0.3, 1.0])
    times = time_to_reach(arrays, hand, hand_speed=2.0, reach_delay=0.15)
    np.testing.assert_allclose(times, np.linalg.norm(arrays.positions - hand, axis=1) / 2 + 0.15,
                               rtol=1e-14)
    # 0.3 s at 0.1 s per step is exactly 3 steps (not 4 from 2.9999999999999996 rounding).
    np.testing.assert_array_equal(reach_steps([0.0, 0.3, 0.31, 1.0], 0.1), [0, 3, 4, 10])


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda c: reachable_mask(c, (0.0, 0.0, np.nan), 0.7), "shoulder_position"),
        (lambda c: reachable_mask(c, (0.0, 0.0, 1.0), 0.0), "arm_length"),
        (lambda c: time_to_reach(c, (0.0, 0.0, 1.0), -1.0, 0.1), "hand_speed"),
        (lambda c: time_to_reach(c, (0.0, 0.0, 1.0), 1.0, -0.1), "reach_delay"),
        (lambda c: reach_steps([0.1, -0.2], 0.1), "times_s"),
        (lambda c: reach_steps([0.1], 0.0), "period"),
        (lambda c: stack_candidates([c[0], "not a candidate"]), "candidates"),
    ],
)
def test_reach_helpers_validate(call, field):
    with pytest.raises(ConfigError, match=field):
        call([_candidate()])


def test_candidate_deep_copy_and_pickle_give_independent_equal_candidates():
    import copy
    import pickle

    from drake_handmpc.hand.command import HandCommand, HandMode

    original = _candidate(name="grip", rotation=rotation_from_normal((-0.6, 0.8, 0.0)))
    assert copy.copy(original) is original  # immutable: sharing is a correct shallow copy
    for clone in (copy.deepcopy(original), pickle.loads(pickle.dumps(original))):
        assert clone is not original and type(clone) is ContactCandidate
        assert clone.position is not original.position
        np.testing.assert_array_equal(clone.position, original.position)
        np.testing.assert_array_equal(clone.rotation, original.rotation)
        assert (clone.mu, clone.max_normal_force, clone.name) == (0.7, 200.0, "grip")
        assert not clone.position.flags.writeable and not clone.rotation.flags.writeable
        with pytest.raises(AttributeError, match="immutable"):
            clone.mu = 2.0
    # A container that holds the candidate twice keeps one copy of it (memo honoured), and
    # a message holding a candidate deep-copies without a hand-written copy of its own.
    pair = copy.deepcopy([original, original])
    assert pair[0] is pair[1] and pair[0] is not original
    command = HandCommand(mode=HandMode.REACHING, target_W=np.ones(3), candidate=original)
    copied = copy.deepcopy(command)
    np.testing.assert_array_equal(copied.candidate.normal, original.normal)
