"""The offscreen animation: hull and projection math against hand computations, and a
tiny GIF written from a synthetic log (no simulation)."""

from __future__ import annotations

import numpy as np
import pytest

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.rendering import animation
from drake_handmpc.stations import humanoid


def test_convex_hull_of_a_square_with_interior_points():
    rng = np.random.default_rng(11)
    interior = rng.uniform(-0.9, 0.9, size=(50, 2))
    corners = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    edge_midpoints = np.array([[0.0, -1.0], [1.0, 0.0]])  # collinear: dropped
    hull = animation.convex_hull_2d(np.vstack([interior, corners, edge_midpoints]))
    assert {tuple(p) for p in hull} == {tuple(p) for p in corners}
    # Counter-clockwise: positive shoelace area, equal to the square's 4 m^2.
    x, y = hull[:, 0], hull[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area == pytest.approx(4.0, abs=1e-12)


def test_convex_hull_matches_brute_force_support_functions():
    """Every direction's support value of the hull equals that of the full point set."""
    rng = np.random.default_rng(5)
    points = rng.normal(size=(200, 2))
    hull = animation.convex_hull_2d(points)
    for angle in np.linspace(0.0, 2.0 * np.pi, 73):
        d = np.array([np.cos(angle), np.sin(angle)])
        assert np.max(hull @ d) == pytest.approx(np.max(points @ d), abs=1e-12)


def test_shape_points_outline_boxes_spheres_cylinders():
    from pydrake.geometry import Box, Cylinder, Sphere

    box = animation.shape_points(Box(0.2, 0.4, 0.6))
    np.testing.assert_allclose(box.max(axis=0), [0.1, 0.2, 0.3], atol=1e-12)
    sphere = animation.shape_points(Sphere(0.1))
    # Its outline in any coordinate plane is the 0.1 m circle, sampled on it.
    np.testing.assert_allclose(np.linalg.norm(sphere, axis=1), 0.1, atol=1e-12)
    cylinder = animation.shape_points(Cylinder(0.05, 0.3))
    np.testing.assert_allclose(np.abs(cylinder[:, 2]), 0.15, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(cylinder[:, :2], axis=1), 0.05, atol=1e-12)


def test_silhouettes_follow_the_floating_base():
    """Translating the pelvis by d moves every outline's bounding box by d's projection."""
    robot = animation.RobotSilhouettes()
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    instance = humanoid.add_humanoid(plant)
    plant.Finalize()
    q0 = humanoid.nominal_positions(plant, instance)
    q1 = humanoid.nominal_positions(plant, instance, x_W=0.3, y_W=-0.2)
    assert q0.shape == (robot.num_positions,)
    front0, front1 = robot.silhouettes(q0, "front"), robot.silhouettes(q1, "front")
    top0, top1 = robot.silhouettes(q0, "top"), robot.silhouettes(q1, "top")
    # Tolerance 1e-9 m: the same kinematics, shifted, in double precision.
    for a, b in zip(front0, front1, strict=True):  # front view: (y, z)
        for reduce in (np.min, np.max):
            np.testing.assert_allclose(reduce(b, axis=0) - reduce(a, axis=0), [-0.2, 0.0],
                                       atol=1e-9)
    for a, b in zip(top0, top1, strict=True):  # top view: (x, y)
        for reduce in (np.min, np.max):
            np.testing.assert_allclose(reduce(b, axis=0) - reduce(a, axis=0), [0.3, -0.2],
                                       atol=1e-9)
    # Standing on the ground: the lowest illustrated point is near the soles (z = 0) and
    # the head tops out below 2 m.
    z = np.concatenate([s[:, 1] for s in front0])
    assert -0.02 < z.min() < 0.02
    assert 1.2 < z.max() < 2.0
    with pytest.raises(ConfigError, match="view"):
        robot.silhouettes(q0, "side")
    with pytest.raises(ConfigError, match="finite"):
        robot.world_points(np.full(robot.num_positions, np.nan))


def test_frame_indices_sample_the_log_at_the_frame_rate():
    times = np.arange(0.0, 2.0 + 1e-9, 0.01)
    indices = animation.frame_indices(times, fps=10.0)
    np.testing.assert_allclose(times[indices], np.arange(0.0, 2.0 + 1e-9, 0.1), atol=1e-9)


def test_write_gif_from_a_synthetic_log(tmp_path):
    from PIL import Image
    from pydrake.multibody.plant import MultibodyPlant

    from drake_handmpc.scenarios.scenario import load_scenario

    scenario = load_scenario(None, "default")
    plant = MultibodyPlant(0.0)
    instance = humanoid.add_humanoid(plant)
    plant.Finalize()
    count = 21  # 0.2 s at the 10 ms log period
    q = np.tile(humanoid.nominal_positions(plant, instance), (count, 1))
    q[:, 5] += np.linspace(0.0, -0.2, count)  # pelvis slides toward the wall (y)

    class Log:
        times_s = np.arange(count) * 0.01
        com = np.tile([0.0, 0.0, 0.78, 0.0, 0.0, 0.0], (count, 1))
        palm_position = np.tile([0.1, -0.3, 0.8], (count, 1))
        hand_force_measured = np.tile([0.0, 30.0, 0.0], (count, 1))
        hand_mode = np.full(count, 2.0)
        chosen_contact = np.full(count, 3.0)

    Log.q = q
    path = animation.write_gif(Log, scenario, tmp_path / "a.gif", fps=10.0, dpi=40)
    with Image.open(path) as image:
        assert image.n_frames == 3  # frames at 0, 0.1 and 0.2 s
        assert image.size == (320, 160)  # 8 x 4 inches at 40 dpi
