"""footsteps.png: the sole rectangles at each touchdown (the humanoid's own sole corners
posed by forward kinematics), the no-step line of the wall, and the figure itself."""

from __future__ import annotations

import numpy as np
import pytest

from drake_handmpc.experiments.footstep_figure import (
    no_step_segments,
    sole_touchdowns,
    write_footsteps_figure,
)
from drake_handmpc.scenarios.scenario import load_scenario
from drake_handmpc.stations import humanoid


def _standing_log(x_W: float, y_W: float, yaw: float, count: int = 30,
                  period_s: float = 0.01):
    """The nominal stance at (x_W, y_W, yaw); the left sole is logged up (5 cm) from
    sample 10 to 19 and down again from 20 on (the pose itself does not move)."""
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    instance = humanoid.add_humanoid(plant)
    plant.Finalize()
    q0 = humanoid.nominal_positions(plant, instance, x_W=x_W, y_W=y_W, yaw=yaw)
    soles = np.zeros((count, 2, 3))
    soles[10:20, 0, 2] = 0.05

    class Log:
        times_s = np.arange(count) * period_s
        q = np.tile(q0, (count, 1))
        sole_positions = soles
        com = np.tile([x_W, y_W, 0.78, 0.0, 0.0, 0.0], (count, 1))

    return Log


def test_touchdowns_are_the_real_sole_rectangles_where_the_feet_came_down():
    yaw = 0.3
    log = _standing_log(0.4, -0.1, yaw)
    touchdowns = sole_touchdowns(log)
    # Left down at 0 s and again at 0.20 s; right down at 0 s.
    assert [(round(td.time_s, 3), td.side) for td in touchdowns] == [
        (0.0, 0), (0.0, 1), (0.2, 0)]
    # By hand: the sole centres are the stance midpoint +- half the nominal foot
    # separation along the heading's left axis, the corners +-L/2 along the heading and
    # +-W/2 across it.
    c, s = np.cos(yaw), np.sin(yaw)
    heading, left = np.array([c, s]), np.array([-s, c])
    middle = np.array([0.4, -0.1])
    for td in touchdowns:
        sign = 1.0 if td.side == 0 else -1.0
        centre = middle + sign * 0.5 * humanoid.NOMINAL_FOOT_SEPARATION_M * left
        np.testing.assert_allclose(td.center_W, centre, atol=1e-9)
        expected = [centre + a * 0.5 * humanoid.FOOT_LENGTH_M * heading
                    + b * 0.5 * humanoid.FOOT_WIDTH_M * left
                    for a, b in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
        np.testing.assert_allclose(td.corners_W, expected, atol=1e-9)


def test_no_step_line_of_the_default_wall():
    scenario = load_scenario(None, "default")
    # The wall's face is at y = -0.65 m, normal +y; footstep centres keep the wall's
    # foot_clearance_m = 0.35 m: the line y = -0.65 + 0.35 = -0.30 m across the box.
    (segment,) = no_step_segments(scenario, ((-0.5, 0.5), (-1.0, 1.0)))
    np.testing.assert_allclose(sorted(p[0] for p in segment), [-0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose([p[1] for p in segment], [-0.30, -0.30], atol=1e-12)
    # A box that does not reach the line holds none of it.
    assert no_step_segments(scenario, ((-0.5, 0.5), (0.0, 1.0))) == []


def test_footsteps_figure_shows_the_wall(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    scenario = load_scenario(None, "default")
    log = _standing_log(0.0, 0.0, 0.0)
    figures = []
    original = plt.Figure.savefig

    def keep(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(plt.Figure, "savefig", keep)
        path = write_footsteps_figure(log, tmp_path / "footsteps.png", scenario)
    assert path.stat().st_size > 10_000
    top = figures[0].axes[0]
    # The wall's face (y = -0.65 m) lies inside the top view, and so do all the soles.
    low, high = top.get_ylim()
    assert low < -0.65 < high and high > 0.1 + 0.5 * humanoid.FOOT_WIDTH_M
    labels = [text.get_text() for text in top.get_legend().get_texts()]
    assert any("no-step line" in label for label in labels)
    assert "wall (surface)" in labels
