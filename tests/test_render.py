"""The Drake-rendered video: what the camera sees where the robot, the wall and the chosen
candidate are (world points projected through the intrinsics, compared with renders
without them), a 3-frame video from a synthetic log, and the one-line fallback where the
renderer cannot be made."""

from __future__ import annotations

import numpy as np
import pytest

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.rendering import render
from drake_handmpc.scenarios.scenario import load_scenario
from drake_handmpc.stations import humanoid

pytestmark = pytest.mark.skipif(not render.render_available()[0],
                                reason=f"no offscreen renderer: {render.render_available()[1]}")

SMALL = (480, 270)  # enough pixels to sample; the demo renders 1280 x 720


@pytest.fixture(scope="module")
def nominal_q():
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    instance = humanoid.add_humanoid(plant)
    plant.Finalize()
    return humanoid.nominal_positions(plant, instance)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(None, "default")


def _synthetic_log(q0, count: int, period_s: float = 0.01):
    q = np.tile(q0, (count, 1))
    q[:, 5] += np.linspace(0.0, -0.1, count)  # the pelvis slides toward the wall (-y)

    class Log:
        times_s = np.arange(count) * period_s
        com = np.tile([0.0, 0.0, 0.78, 0.0, 0.0, 0.0], (count, 1))
        palm_position = np.tile([0.1, -0.45, 0.9], (count, 1))
        hand_force_measured = np.tile([0.0, 60.0, 0.0], (count, 1))
        hand_mode = np.full(count, 2.0)
        chosen_contact = np.full(count, 3.0)

    Log.q = q
    return Log


def _pixel(image, uv) -> np.ndarray:
    u, v = np.round(uv).astype(int)
    assert 0 <= u < image.shape[1] and 0 <= v < image.shape[0], uv
    return image[v, u].astype(float)


def test_camera_looks_at_its_target_and_projects_like_a_pinhole(scenario):
    renderer = render.DemoRenderer(scenario, width=SMALL[0], height=SMALL[1])
    eye, target = renderer.camera_eye_target(np.array([0.0, 0.0, 0.8]))
    uv = renderer.project([target, eye + (eye - target)])
    # The target is on the optical axis: the principal point (half the image size).
    np.testing.assert_allclose(uv[0], [SMALL[0] / 2 - 0.5, SMALL[1] / 2 - 0.5], atol=0.51)
    assert np.all(np.isnan(uv[1]))  # behind the camera
    # A point 1 m above the target, at the target's depth d: v shrinks by f / d pixels.
    depth = np.linalg.norm(target - eye)
    up = renderer.project([target + renderer.X_WC.rotation().matrix() @ [0, -1.0, 0]])[0]
    assert uv[0][1] - up[1] == pytest.approx(renderer.info.focal_y() / depth, rel=1e-9)


def test_rendered_pixels_show_the_robot_the_wall_and_the_chosen_candidate(scenario,
                                                                           nominal_q):
    renderer = render.DemoRenderer(scenario, width=SMALL[0], height=SMALL[1])
    with_robot = renderer.render(nominal_q, chosen=1)
    hidden = nominal_q.copy()
    hidden[6] = -20.0  # the pelvis 20 m below the floor: the background alone
    background = renderer.render(hidden, chosen=-1)
    assert with_robot.shape == (SMALL[1], SMALL[0], 3)
    # The robot: its torso's and pelvis's centres of mass, from the plant's kinematics.
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(0.0)
    instance = humanoid.add_humanoid(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, instance, nominal_q)
    for name in ("torso", "pelvis"):
        body = plant.GetBodyByName(name, instance)
        point = plant.EvalBodyPoseInWorld(context, body).multiply(body.default_com())
        uv = renderer.project([point])[0]
        difference = np.abs(_pixel(with_robot, uv) - _pixel(background, uv)).max()
        assert difference > 30.0, (name, point, difference)
    # The wall: a point on its face near the top is wall-colored, where the same view
    # without the wall shows the sky (the clear color).
    wall = scenario.surfaces[0]
    face_point = wall.origin_W() + wall.rotation_WA() @ np.array([0.0, 0.5, 1.9])
    uv = renderer.project([face_point])[0]
    no_wall = load_scenario(None, "default", "{surfaces: []}")
    sky = render.DemoRenderer(no_wall, width=SMALL[0], height=SMALL[1]).render(nominal_q)
    np.testing.assert_allclose(_pixel(sky, uv), 255 * np.array(render._BACKGROUND), atol=3)
    assert np.abs(_pixel(background, uv) - _pixel(sky, uv)).max() > 30.0
    # The chosen candidate wears the green marker; another one shows its blue disc.
    chosen = renderer.project([wall.candidate_position_W(wall.candidates[1])])[0]
    r, g, b = _pixel(with_robot, chosen)
    assert g > r + 40 and g > b + 40, (r, g, b)
    other = renderer.project([wall.candidate_position_W(wall.candidates[0])])[0]
    r, g, b = _pixel(with_robot, other)
    assert b > r + 40, (r, g, b)
    with pytest.raises(ConfigError, match="finite"):
        renderer.render(np.full_like(nominal_q, np.nan))


def test_video_reaches_the_fall_with_its_banner_and_whole_centisecond_gif(tmp_path, scenario,
                                                                          nominal_q):
    import imageio_ffmpeg
    from PIL import Image

    # 0.24 s at 10 ms, fallen at its last sample: frames on the 10 fps clock at 0, 0.1,
    # 0.2 s and the fall's sample at 0.24 s.
    log = _synthetic_log(nominal_q, count=25)
    log.fell, log.fall_time_s, log.fall_reason = True, 0.24, "body_contact"
    result = render.write_video(log, scenario, tmp_path, fps=10.0, gif_fps=5.0,
                                frame_png=0.1)
    assert result["frames"] == 4
    # The MP4 holds the fall's frame FALL_HOLD_S = 1 s longer: 4 + 10 frames at 10 fps.
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "demo.mp4"))
    assert frames == 4 + round(render.FALL_HOLD_S * 10)
    # The GIF: every second frame and the last, 20 cs each (5 fps exactly), the last held.
    assert result["gif_fps"] == 5.0
    with Image.open(tmp_path / "demo.gif") as gif:
        assert gif.n_frames == 3
        assert gif.size == (render.WIDTH_PX, render.HEIGHT_PX)
        delays = []
        for number in range(gif.n_frames):
            gif.seek(number)
            delays.append(gif.info["duration"])
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB")).astype(float)
    assert delays == [200, 200, 200 + 1000 * render.FALL_HOLD_S]
    # The banner (white on red) at the right of the caption band, above the scene: its
    # right margin, between the text (40 px from the edge) and the box (22 px).
    overlay = render.Overlay(render.WIDTH_PX, render.HEIGHT_PX)
    r, g, b = _pixel(last, (render.WIDTH_PX - 30, 0.5 * overlay.caption_height))
    assert r > g + 80 and r > b + 80, (r, g, b)
    with Image.open(tmp_path / "demo_frame.png") as still:
        frame = np.asarray(still.convert("RGB")).astype(float)
    # No banner before the fall: the caption band is white there.
    np.testing.assert_allclose(
        _pixel(frame, (render.WIDTH_PX - 30, 0.5 * overlay.caption_height)), 255, atol=1)
    # The hand-force arrow (drawn red) starts at the palm's projection into the scene band.
    renderer = render.DemoRenderer(scenario, height=overlay.scene_height,
                                   focus=render._focus(log))
    top = np.array([0.0, overlay.scene_top])
    palm = renderer.project([log.palm_position[0]])[0] + top
    tip = renderer.project([log.palm_position[0]
                            + render.FORCE_ARROW_M_PER_N * log.hand_force_measured[0]])[0] + top
    assert overlay.scene_top < palm[1] < overlay.scene_top + overlay.scene_height
    r, g, b = _pixel(frame, palm + 0.5 * (tip - palm))
    assert r > g + 80 and r > b + 80, (r, g, b)


@pytest.mark.parametrize("fps", [2.0, 5.0, 6.0, 10.0, 12.0, 30.0])
def test_push_arrow_is_on_every_frame_the_push_overlaps_and_held(fps):
    from drake_handmpc.core.config import PushConfig

    rng = np.random.default_rng(7)
    period = 1.0 / fps
    frames = np.arange(0.0, 4.0, period)
    for _ in range(20):
        push = PushConfig(force_n=150.0, start_s=float(rng.uniform(1.0, 2.0)),
                          duration_s=float(rng.uniform(0.01, 0.2)))
        end = push.start_s + push.duration_s
        shown = np.array([render.push_shown(push, t, period) for t in frames])
        overlaps = (frames + 0.5 * period > push.start_s) & (frames - 0.5 * period < end)
        assert overlaps.any() and np.all(shown[overlaps])
        # Held: every frame from the push's first one to PUSH_MIN_VISIBLE_S past its
        # start, and none before it or after both the push and the hold are over.
        first = np.flatnonzero(overlaps)[0]
        held = (frames >= frames[first]) & (frames < push.start_s + render.PUSH_MIN_VISIBLE_S)
        assert np.all(shown[held])
        assert not np.any(shown[:first])
        late = (frames - 0.5 * period >= end) & (
            frames >= push.start_s + render.PUSH_MIN_VISIBLE_S)
        assert not np.any(shown[late])
    assert not render.push_shown(PushConfig(force_n=0.0), 2.0, period)


def test_fall_banner_names_the_time_and_the_reason():
    class Log:
        fell, fall_time_s, fall_reason = True, 3.06, "body_contact"

    assert render.fall_banner(Log, 3.0) == ""
    assert render.fall_banner(Log, 3.06) == "fell at 3.06 s (body contact)"
    Log.fell = False
    assert render.fall_banner(Log, 3.1) == ""


def test_without_a_renderer_one_line_and_the_2d_gif(tmp_path, capsys, monkeypatch, scenario,
                                                    nominal_q):
    """A backend that cannot be made: the probe (a child process) says why, the demo's
    video step prints one line and falls back to the matplotlib GIF."""
    from PIL import Image

    monkeypatch.setattr(render, "BACKEND", "NoSuchBackend")
    ok, reason = render.render_available()
    assert not ok and "NoSuchBackend" in reason
    with pytest.raises(ConfigError, match="not available"):
        render.DemoRenderer(scenario)
    paths = render.write_demo_video(_synthetic_log(nominal_q, 21), scenario, tmp_path,
                                    fps=10.0, gif_fps=10.0)
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1 and "not available" in lines[0], lines
    assert [p.name for p in paths] == ["demo.gif"]
    assert not (tmp_path / "demo.mp4").exists()
    with Image.open(tmp_path / "demo.gif") as gif:
        assert gif.n_frames == 3
