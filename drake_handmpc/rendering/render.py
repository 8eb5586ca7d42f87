"""A 3-D video of a logged humanoid run, rendered offscreen by Drake's own renderer.

The replay is separate from the simulation: a fresh ``MultibodyPlant`` holds the same
humanoid, the scenario's surfaces with their candidate points, a tiled floor and one free
marker body that highlights the chosen candidate; a ``SceneGraph`` with ``RenderEngineVtk`` (EGL
backend: no display, no Meshcat) renders it. Every frame sets the logged positions
``q`` and asks ``QueryObject.RenderColorImage`` for the scene band of a 1280 x 720
frame (a caption band above it gives the time, the hand mode and the force, a timeline
band below it the hand modes and the push); the push and the measured hand force are
drawn on the scene as arrows projected through the camera intrinsics (hand force:
:data:`FORCE_ARROW_M_PER_N` meters per newton), the push held for
:data:`PUSH_MIN_VISIBLE_S`, and a run that fell ends on a "fell at t s (reason)" banner.

:func:`write_video` writes ``demo.mp4`` (H.264 through the ffmpeg binary that the
``imageio-ffmpeg`` wheel ships) and ``demo.gif`` (Pillow). :func:`render_available`
tries the renderer once in a child process, so a machine without EGL gets a one-line
reason instead of a crash. Nothing here runs inside the simulation loop. The arrows,
caption and timeline are drawn by :mod:`drake_handmpc.rendering.overlay`.
"""

from __future__ import annotations

import functools
import subprocess
import sys
from pathlib import Path

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_positive
from drake_handmpc.rendering.animation import frame_indices
from drake_handmpc.rendering.overlay import (  # noqa: F401  (MODE_NAMES, MODE_COLORS: importable here)
    MODE_COLORS,
    MODE_NAMES,
    PUSH_RGB,
    Overlay,
    mode_spans,
)

RENDERER_NAME = "drake_handmpc_vtk"
BACKEND = "EGL"
"""RenderEngineVtk's OpenGL backend: EGL renders without a display."""
WIDTH_PX = 1280
HEIGHT_PX = 720
FOV_Y_RAD = np.deg2rad(40.0)
FORCE_ARROW_M_PER_N = 0.004
"""Drawn length of the hand-force and push arrows per newton, in meters (100 N -> 0.4 m)."""
HIDDEN_Z_M = -50.0
"""Where the chosen-candidate marker waits while no candidate is chosen (below the floor)."""
PUSH_MIN_VISIBLE_S = 0.6
"""The push arrow stays on screen at least this long from the push's start, s: a 0.1 s
push would otherwise span one or two frames. It is drawn on every frame whose interval
overlaps the push and then held; its label gives the push's true span, and so does the
timeline."""
FALL_HOLD_S = 1.0
"""A run that fell ends on the fall's frame, with its banner, held this long, s."""
FALL_REASON_TEXT = {"pelvis_low": "pelvis too low", "body_contact": "body contact",
                    "simulation_error": "simulation error"}
"""The banner's words for each ``fall_reason``."""

_BACKGROUND = (0.92, 0.94, 0.97)
_FLOOR_TILE_M = 0.5
_FLOOR_COLORS = ((0.80, 0.80, 0.78), (0.70, 0.71, 0.70))
_WALL_COLOR = (0.93, 0.88, 0.80, 1.0)
_CANDIDATE_COLOR = (0.20, 0.45, 0.85, 1.0)
_CHOSEN_COLOR = (0.10, 0.85, 0.25, 1.0)
_FORCE_RGB = (215, 40, 40)
_PUSH_RGB = PUSH_RGB

_PROBE = """
import sys
import numpy as np
from pydrake.geometry import (ClippingRange, ColorRenderCamera, MakeRenderEngineVtk,
    RenderCameraCore, RenderEngineVtkParams, SceneGraph)
from pydrake.math import RigidTransform
from pydrake.systems.sensors import CameraInfo
sg = SceneGraph()
sg.AddRenderer("probe", MakeRenderEngineVtk(RenderEngineVtkParams(backend=sys.argv[1])))
context = sg.CreateDefaultContext()
query = sg.get_query_output_port().Eval(context)
camera = ColorRenderCamera(RenderCameraCore("probe", CameraInfo(8, 8, 1.0),
                                            ClippingRange(0.1, 10.0), RigidTransform()))
image = query.RenderColorImage(camera, sg.world_frame_id(), RigidTransform())
assert np.asarray(image.data).shape == (8, 8, 4)
"""


def render_available() -> tuple[bool, str]:
    """(True, "") when Drake's VTK renderer with the :data:`BACKEND` backend renders
    here; else (False, the reason in one line). Tried in a child process (a missing GL
    library can abort the process that tries), once per process and backend."""
    return _probe(BACKEND)


@functools.lru_cache(maxsize=4)
def _probe(backend: str) -> tuple[bool, str]:
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE, backend], capture_output=True,
                              text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as error:
        return False, f"the render probe did not finish ({error})"
    if done.returncode == 0:
        return True, ""
    lines = [line for line in (done.stderr or "").strip().splitlines() if line.strip()]
    return False, (lines[-1] if lines else f"the render probe exited {done.returncode}")


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """The camera pose X_WC for Drake's camera frame (x right, y down, z forward)."""
    from pydrake.math import RigidTransform, RotationMatrix

    eye = np.asarray(eye, dtype=float)
    forward = np.asarray(target, dtype=float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, dtype=float))
    if np.linalg.norm(right) < 1e-9:
        raise ConfigError(f"camera eye={eye.tolist()} looks along up={list(up)}")
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return RigidTransform(RotationMatrix(np.column_stack([right, down, forward])), eye)


class DemoRenderer:
    """Renders the humanoid next to a scenario's surfaces from logged positions.

    Args:
        scenario: the run's Scenario (its surfaces and candidates are drawn; the camera
            is placed from the side of its first surface).
        width, height: image size in pixels.
        focus: (3,) the world point the camera looks at, in meters (default: the
            robot's nominal CoM, 0.8 m up).

    Raises ConfigError when the renderer cannot be made (see :func:`render_available`).
    """

    def __init__(self, scenario, *, width: int = WIDTH_PX, height: int = HEIGHT_PX,
                 focus=None):
        from pydrake.geometry import (
            ClippingRange,
            ColorRenderCamera,
            LightParameter,
            MakeRenderEngineVtk,
            RenderCameraCore,
            RenderEngineVtkParams,
        )
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.sensors import CameraInfo

        from drake_handmpc.stations import humanoid

        if int(width) != width or int(height) != height or width < 16 or height < 16:
            raise ConfigError(f"image size {width!r} x {height!r} must be integers >= 16 px")
        self.scenario = scenario
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self._instance = humanoid.add_humanoid(plant, scene_graph)
        self._marker = self._add_scene(plant, scene_graph)
        plant.Finalize()
        params = RenderEngineVtkParams(
            backend=BACKEND, default_clear_color=np.array(_BACKGROUND),
            lights=[LightParameter(type="directional", frame="world", intensity=1.0,
                                   direction=np.array([-0.3, -0.75, -0.9])),
                    LightParameter(type="directional", frame="camera", intensity=0.55,
                                   direction=np.array([0.0, 0.0, 1.0]))],
            # No shadows: with cast_shadows a frame took about twice as long here and the
            # 1024 px shadow map left acne on the legs.
            cast_shadows=False)
        try:
            scene_graph.AddRenderer(RENDERER_NAME, MakeRenderEngineVtk(params))
        except Exception as error:  # pydrake raises RuntimeError without EGL
            raise ConfigError(f"Drake's VTK renderer is not available: {error}") from error
        self._diagram = builder.Build()
        self._context = self._diagram.CreateDefaultContext()
        self._plant = plant
        self._plant_context = plant.GetMyContextFromRoot(self._context)
        self._scene_graph = scene_graph
        self._sg_context = scene_graph.GetMyContextFromRoot(self._context)
        self.num_positions = plant.num_positions(self._instance)
        self.info = CameraInfo(int(width), int(height), FOV_Y_RAD)
        self._camera = ColorRenderCamera(RenderCameraCore(
            RENDERER_NAME, self.info, ClippingRange(0.05, 40.0), _identity()), False)
        focus = (np.array([0.0, 0.0, 0.8]) if focus is None
                 else np.asarray(focus, dtype=float).reshape(3))
        self.X_WC = look_at(*self.camera_eye_target(focus))
        self._candidates = self.scenario.contact_candidates()

    def camera_eye_target(self, focus) -> tuple[np.ndarray, np.ndarray]:
        """A three-quarter front view: in front of the robot (+x), on the side away from
        the wall, a little above the shoulders; it looks at a point between the robot
        and the wall so both are in the picture."""
        faces = self.scenario.environment().faces_W()
        target = np.array(focus, dtype=float)
        side = np.array([0.0, 1.0, 0.0])
        if faces:  # the first surface (the wall of the shipped scenarios)
            to_wall = faces[0][0][:2] - target[:2]
            if np.linalg.norm(to_wall) > 1e-6:
                side = np.array([*(-to_wall / np.linalg.norm(to_wall)), 0.0])
            target[:2] += 0.35 * to_wall
        forward = np.array([1.0, 0.0, 0.0])
        eye = target + 3.4 * forward + 1.1 * side + np.array([0.0, 0.0, 0.6])
        target[2] = 0.75
        return eye, target

    def _add_scene(self, plant, scene_graph):
        """The floor (a checker texture), the surfaces, their candidates (discs) as anchored
        geometry with the perception role only (what the camera sees), and the
        chosen-candidate marker (a free body); returns the marker body."""
        from pydrake.geometry import Box, Cylinder, GeometryInstance, Sphere
        from pydrake.math import RigidTransform, RotationMatrix
        from pydrake.multibody.tree import SpatialInertia

        source = plant.get_source_id()

        def add(name, X_WG, shape, rgba, texture=None):
            instance = GeometryInstance(X_WG, shape, name)
            instance.set_perception_properties(_perception(rgba, texture))
            scene_graph.RegisterAnchoredGeometry(source, instance)

        tiles = 24
        add("floor", RigidTransform([0.0, 0.0, -0.01]),
            Box(tiles * _FLOOR_TILE_M, tiles * _FLOOR_TILE_M, 0.02), (1.0, 1.0, 1.0, 1.0),
            self._checker_texture(tiles))
        environment = self.scenario.environment()
        for surface in environment.surfaces:
            for box in surface.visual_boxes():
                color = _WALL_COLOR if surface.kind == "wall" else (*box.color[:3], 1.0)
                add(box.name, RigidTransform(RotationMatrix(box.R_WB), box.p_WB),
                    Box(*box.size_m), color)
        for candidate in environment.contact_candidates():
            normal = candidate.normal
            # A disc (a short cylinder, its axis along the normal) on the face.
            centre = candidate.position + 0.004 * normal
            add(f"candidate_{candidate.name}",
                RigidTransform(RotationMatrix(_rotation_z_to(normal)), centre),
                Cylinder(0.04, 0.008), _CANDIDATE_COLOR)
        marker = plant.AddRigidBody("chosen_marker", plant.AddModelInstance("chosen_marker"),
                                    SpatialInertia.SolidSphereWithMass(0.1, 0.05))
        instance = GeometryInstance(_identity(), Sphere(0.055), "chosen_marker")
        instance.set_perception_properties(_perception(_CHOSEN_COLOR))
        scene_graph.RegisterGeometry(source, plant.GetBodyFrameIdOrThrow(marker.index()),
                                     instance)
        return marker

    def _checker_texture(self, tiles: int) -> str:
        """A PNG of ``tiles`` x ``tiles`` squares in a temporary folder kept with the
        renderer; returns its path."""
        import tempfile

        from PIL import Image

        self._texture_dir = tempfile.TemporaryDirectory(prefix="drake_handmpc_render_")
        parity = np.add.outer(np.arange(tiles), np.arange(tiles)) % 2
        colors = np.array([[int(255 * c) for c in rgb] for rgb in _FLOOR_COLORS],
                          dtype=np.uint8)
        path = Path(self._texture_dir.name) / "floor.png"
        Image.fromarray(colors[parity]).resize((16 * tiles, 16 * tiles),
                                               Image.Resampling.NEAREST).save(path)
        return str(path)

    def render(self, q, chosen: int = -1) -> np.ndarray:
        """The (height, width, 3) uint8 image with the humanoid at positions ``q`` and
        candidate ``chosen`` highlighted (-1: none)."""
        from pydrake.math import RigidTransform

        q = np.asarray(q, dtype=float)
        if q.shape != (self.num_positions,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"q of shape {q.shape} must be finite with {self.num_positions} "
                              "entries (the humanoid's positions)")
        self._plant.SetPositions(self._plant_context, self._instance, q)
        candidates = self._candidates
        position = np.array([0.0, 0.0, HIDDEN_Z_M])
        if 0 <= chosen < len(candidates):
            candidate = candidates[chosen]
            position = candidate.position + 0.02 * candidate.normal
        self._plant.SetFreeBodyPose(self._plant_context, self._marker, RigidTransform(position))
        query = self._scene_graph.get_query_output_port().Eval(self._sg_context)
        image = query.RenderColorImage(self._camera, self._scene_graph.world_frame_id(),
                                       self.X_WC)
        return np.asarray(image.data)[:, :, :3].copy()

    def project(self, points_W) -> np.ndarray:
        """Pixel coordinates (N, 2) (u right, v down) of world points (N, 3), through the
        camera's pinhole intrinsics; NaN for points behind the camera."""
        points_W = np.asarray(points_W, dtype=float).reshape(-1, 3)
        X_CW = self.X_WC.inverse()
        p_C = (X_CW.rotation().matrix() @ points_W.T).T + X_CW.translation()
        uv = np.full((len(p_C), 2), np.nan)
        ahead = p_C[:, 2] > 1e-6
        uv[ahead, 0] = self.info.focal_x() * p_C[ahead, 0] / p_C[ahead, 2] + self.info.center_x()
        uv[ahead, 1] = self.info.focal_y() * p_C[ahead, 1] / p_C[ahead, 2] + self.info.center_y()
        return uv

    def torso_position(self, q) -> np.ndarray:
        """Where the push acts: the torso's centre of mass in world at ``q``, in meters."""
        self._plant.SetPositions(self._plant_context, self._instance, np.asarray(q, float))
        torso = self._plant.GetBodyByName("torso", self._instance)
        X_WB = self._plant.EvalBodyPoseInWorld(self._plant_context, torso)
        return X_WB.multiply(torso.default_com())


def _perception(rgba, texture=None):
    from pydrake.geometry import PerceptionProperties, RenderLabel, Rgba

    properties = PerceptionProperties()
    properties.AddProperty("phong", "diffuse", Rgba(*rgba))
    if texture is not None:
        properties.AddProperty("phong", "diffuse_map", texture)
    properties.AddProperty("label", "id", RenderLabel.kDontCare)
    return properties


def _identity():
    from pydrake.math import RigidTransform

    return RigidTransform()


def _rotation_z_to(direction) -> np.ndarray:
    """A rotation whose z axis is the unit ``direction``."""
    from drake_handmpc.core.contacts import rotation_from_normal

    return rotation_from_normal(direction)


def push_shown(push, t: float, frame_period_s: float) -> bool:
    """Whether the push arrow is on the frame at ``t`` (s) of a video with frames every
    ``frame_period_s`` (s): the frame's interval [t - T/2, t + T/2) overlaps the push,
    or the push started less than :data:`PUSH_MIN_VISIBLE_S` before it."""
    if push.force_n <= 0.0 or push.duration_s <= 0.0:
        return False
    start, end = push.start_s, push.start_s + push.duration_s
    low, high = t - 0.5 * frame_period_s, t + 0.5 * frame_period_s
    return high > start and (low < end or t < start + PUSH_MIN_VISIBLE_S)


def fall_banner(log, t: float) -> str:
    """"fell at 3.06 s (body contact)" on the frames from the log's fall on, else ""."""
    fall = float(getattr(log, "fall_time_s", float("nan")))
    if not getattr(log, "fell", False) or not np.isfinite(fall) or t < fall - 1e-9:
        return ""
    reason = str(getattr(log, "fall_reason", "") or "")
    words = FALL_REASON_TEXT.get(reason, reason.replace("_", " "))
    return f"fell at {fall:.2f} s" + (f" ({words})" if words else "")


def annotated_frame(renderer: DemoRenderer, overlay: Overlay, log, k: int,
                    mode_spans: list, frame_period_s: float = 0.1) -> np.ndarray:
    """Log sample ``k`` rendered into the overlay's scene band, with its arrows, caption,
    timeline and, from a fall on, the fall banner; ``frame_period_s``: the video's frame
    period, s (the push arrow's visibility, :func:`push_shown`)."""
    scenario = renderer.scenario
    q = np.asarray(log.q[k], dtype=float)
    chosen = int(round(float(log.chosen_contact[k]))) if len(log.chosen_contact) > k else -1
    image = overlay.frame(renderer.render(q, chosen))
    shift = np.array([0.0, float(overlay.scene_top)])
    t = float(log.times_s[k])
    t0, t1 = float(log.times_s[0]), float(log.times_s[-1])
    push = scenario.push
    force = np.nan_to_num(np.asarray(log.hand_force_measured[k], dtype=float))
    palm = np.asarray(log.palm_position[k], dtype=float)
    mode = int(round(float(log.hand_mode[k]))) % 4 if len(log.hand_mode) > k else 0
    arrows = []
    magnitude = float(np.linalg.norm(force))
    if magnitude > 1.0:
        uv = renderer.project([palm, palm + FORCE_ARROW_M_PER_N * force]) + shift
        arrows.append((uv[0], uv[1], _FORCE_RGB, f"{magnitude:.0f} N", False))
    if push_shown(push, t, frame_period_s):
        vector = np.asarray(push.force_vector(), dtype=float)
        point = renderer.torso_position(q)
        uv = renderer.project([point - FORCE_ARROW_M_PER_N * vector, point]) + shift
        end = push.start_s + push.duration_s
        label = f"push {push.force_n:.0f} N, {push.start_s:.2f}-{end:.2f} s"
        arrows.append((uv[0], uv[1], _PUSH_RGB, label, True))
    names = [c.name for c in scenario.contact_candidates()]
    contact = names[chosen] if 0 <= chosen < len(names) else "none"
    lines = [
        (f"t = {t:4.2f} s     hand: {MODE_NAMES[mode]}", MODE_COLORS[mode] if mode else
         (40, 40, 40), True),
        (f"hand force {magnitude:5.1f} N     chosen contact: {contact}", (40, 40, 40), False),
        (f"arrow scale: 100 N = {100 * FORCE_ARROW_M_PER_N:.1f} m     scenario "
         f"'{scenario.name}', hand {'on' if scenario.hand_enabled else 'off'}",
         (90, 90, 90), False),
    ]
    span = max(t1 - t0, 1e-9)
    push_span = None
    if push.force_n > 0.0 and push.duration_s > 0.0:
        push_span = ((push.start_s - t0) / span, (push.start_s + push.duration_s - t0) / span)
    return overlay.compose(image, arrows, lines,
                           ((t - t0) / span, mode_spans, push_span, t1 - t0),
                           banner=fall_banner(log, t))


def write_video(log, scenario, out_dir, *, fps: float = 15.0, gif_fps: float = 10.0,
                width: int = WIDTH_PX, height: int = HEIGHT_PX, progress: bool = False,
                stem: str = "demo", frame_png=None) -> dict:
    """Renders the run into ``out_dir/<stem>.mp4`` and ``out_dir/<stem>.gif``.

    Args:
        log: a :class:`drake_handmpc.running.run_log.SimulationLog` of the humanoid.
        scenario: the run's Scenario (wall, candidates, push).
        fps: MP4 frames per second of simulated time (it plays in real time).
        gif_fps: GIF frame rate: every ``round(fps / gif_fps)``-th frame, each shown for
            a whole number of centiseconds (a GIF's delay unit), so the GIF runs at
            ``100 / round(100 * every / fps)`` frames per second (returned as
            ``gif_fps``; 5 at ``fps`` 10, the demo's default).
        width, height: pixels (1280 x 720 by default).
        frame_png: also save the frame closest to this time (s) as ``<stem>_frame.png``.
    Returns:
        ``{"paths": [...], "frames": n, "render_s_per_frame": s, "mp4": reason or "",
        "seconds": total, "gif_fps": the GIF's real rate}``; without the ffmpeg binary
        the MP4 is skipped and ``mp4`` says why (the GIF is still written).

    The frames follow a ``fps`` clock from the log's first sample and always include its
    last one (a log cut at a fall ends on the fall); a run that fell ends on that frame,
    with its banner, held for :data:`FALL_HOLD_S`.
    """
    import time

    from PIL import Image

    start = time.perf_counter()
    require_positive("fps", fps)
    require_positive("gif_fps", gif_fps)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    overlay = Overlay(int(width), int(height))
    renderer = DemoRenderer(scenario, width=width, height=overlay.scene_height,
                            focus=_focus(log))
    q = np.asarray(log.q, dtype=float)
    if q.ndim != 2 or q.shape[1] != renderer.num_positions:
        raise ConfigError(f"log.q of shape {q.shape} does not match the humanoid "
                          f"({renderer.num_positions} positions)")
    clock = np.append(frame_indices(log.times_s, fps), len(q) - 1)
    frames = [int(k) for k in np.unique(clock) if np.all(np.isfinite(q[k]))]
    if not frames:
        raise ConfigError("the log holds no finite configuration to render")
    spans = mode_spans(log.times_s, log.hand_mode if len(log.hand_mode) else
                        np.zeros(len(log.times_s)))
    gif_every = max(1, int(round(fps / gif_fps)))
    gif_delay_cs = max(2, int(round(100.0 * gif_every / fps)))  # browsers treat 0-1 as 10
    held = bool(getattr(log, "fell", False)) and bool(fall_banner(log, float(
        log.times_s[frames[-1]])))
    writer, mp4_reason = _mp4_writer(out_dir / f"{stem}.mp4", width, height, fps)
    gif_frames = []
    still_k = None
    if frame_png is not None:
        still_k = int(np.argmin(np.abs(np.asarray(log.times_s)[frames] - float(frame_png))))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(frames), desc="video", unit="frame", leave=False)
    paths = []
    render_time = 0.0
    try:
        for number, k in enumerate(frames):
            tick = time.perf_counter()
            frame = annotated_frame(renderer, overlay, log, k, spans, 1.0 / fps)
            render_time += time.perf_counter() - tick
            last = number == len(frames) - 1
            repeats = 1 + (int(round(FALL_HOLD_S * fps)) if held and last else 0)
            if writer is not None:
                for _ in range(repeats):
                    writer.send(np.ascontiguousarray(frame))
            if number % gif_every == 0 or last:
                gif_frames.append(Image.fromarray(frame))
            if still_k == number:
                still = Image.fromarray(frame)
                path = out_dir / f"{stem}_frame.png"
                still.save(path, optimize=True)
                paths.append(path)
            if bar is not None:
                bar.update(1)
    finally:
        if writer is not None:
            writer.close()
        if bar is not None:
            bar.close()
    if writer is not None:
        paths.append(out_dir / f"{stem}.mp4")
    delays_ms = [10 * gif_delay_cs] * len(gif_frames)
    if held:
        delays_ms[-1] += 10 * int(round(100 * FALL_HOLD_S))
    paths.append(_write_gif(gif_frames, out_dir / f"{stem}.gif", delays_ms))
    return {"paths": paths, "frames": len(frames),
            "render_s_per_frame": render_time / len(frames), "mp4": mp4_reason,
            "seconds": time.perf_counter() - start, "gif_fps": 100.0 / gif_delay_cs}


def _focus(log) -> np.ndarray:
    """The camera's focus: the mean logged CoM over the run, 0.8 m up."""
    com = np.asarray(log.com, dtype=float)[:, :2]
    com = com[np.all(np.isfinite(com), axis=1)]
    centre = com.mean(axis=0) if len(com) else np.zeros(2)
    return np.array([centre[0], centre[1], 0.8])


def _mp4_writer(path: Path, width: int, height: int, fps: float):
    """A started imageio-ffmpeg frame writer (H.264, yuv420p), or (None, why not)."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None, "imageio-ffmpeg is not installed (pip install imageio-ffmpeg)"
    writer = imageio_ffmpeg.write_frames(
        str(path), (int(width), int(height)), fps=float(fps), codec="libx264",
        pix_fmt_out="yuv420p", quality=7, macro_block_size=8,
        output_params=["-movflags", "+faststart"])
    writer.send(None)  # starts ffmpeg
    return writer, ""


def _write_gif(frames: list, path: Path, durations_ms: list) -> Path:
    """One palette from a few frames, shared by all (stable colors, a smaller file);
    ``durations_ms``: each frame's delay, whole centiseconds (in ms)."""
    from PIL import Image

    sample = frames[:: max(1, len(frames) // 6)][:6]
    width, height = frames[0].size
    # A strip of the marker, arrow and mode colors, large enough that the median cut gives
    # each its own palette entry (small areas would otherwise merge into their neighbours).
    keys = [tuple(int(255 * c) for c in _CHOSEN_COLOR[:3]),
            tuple(int(255 * c) for c in _CANDIDATE_COLOR[:3]), _FORCE_RGB, _PUSH_RGB,
            *MODE_COLORS]
    strip = height // 2
    mosaic = Image.new("RGB", (width, height * len(sample) + strip))
    for i, frame in enumerate(sample):
        mosaic.paste(frame, (0, i * height))
    block = width // len(keys)
    for i, rgb in enumerate(keys):
        mosaic.paste(rgb, (i * block, height * len(sample), (i + 1) * block, mosaic.height))
    palette = mosaic.quantize(colors=192, method=Image.Quantize.MEDIANCUT)
    images = [frame.quantize(palette=palette, dither=Image.Dither.NONE) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:],
                   duration=[int(d) for d in durations_ms], loop=0, optimize=False)
    return path


def write_demo_video(log, scenario, out_dir, *, fps: float = 10.0, gif_fps: float = 5.0,
                     progress: bool = False, stem: str = "demo") -> list[Path]:
    """``<stem>.mp4`` and ``<stem>.gif`` rendered by Drake (:func:`write_video`); where
    the renderer is not available, one line says so and ``<stem>.gif`` is the 2-D
    matplotlib animation (:func:`drake_handmpc.rendering.animation.write_gif`) instead. Prints one
    line either way; returns the paths written."""
    ok, reason = render_available()
    out_dir = Path(out_dir)
    if not ok:
        from drake_handmpc.rendering.animation import write_gif

        print(f"  video: Drake's offscreen renderer ({BACKEND}) is not available here "
              f"({reason}); {stem}.gif is the 2-D animation, no {stem}.mp4")
        return [write_gif(log, scenario, out_dir / f"{stem}.gif", fps=gif_fps,
                          progress=progress)]
    result = write_video(log, scenario, out_dir, fps=fps, gif_fps=gif_fps, progress=progress,
                         stem=stem)
    note = f"; no {stem}.mp4: {result['mp4']}" if result["mp4"] else ""
    print(f"  video: {result['frames']} frames at {WIDTH_PX}x{HEIGHT_PX} "
          f"({stem}.gif at {result['gif_fps']:.4g} fps), "
          f"{1e3 * result['render_s_per_frame']:.0f} ms per frame, "
          f"{result['seconds']:.1f} s in all{note}")
    return result["paths"]
