"""The fallback animation of a logged humanoid run: matplotlib, two 2-D views, a GIF.

The demo's video is rendered by Drake (:mod:`drake_handmpc.rendering.render`); this module writes
``demo.gif`` only where that renderer is not available (no EGL). No Meshcat and no
renderer: the robot's illustration geometries (boxes, cylinders,
spheres, read from the SceneGraph inspector) are posed from the logged generalized
positions ``q`` with the plant's forward kinematics, sampled as surface points, projected
onto two planes and drawn as their convex hulls (the exact silhouette of a convex
shape under orthographic projection). The wall, its candidates (the chosen one
highlighted), the measured hand force and the push are drawn on top.

Views: a front view (the y-z plane, looking along +x: the wall on the robot's right
appears as a vertical band) and a top view (the x-y plane).

:func:`robot_silhouettes` is the pure part (tested against hand-computed projections);
:func:`write_gif` renders and saves. Nothing is printed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_positive

VIEWS = {"front": (1, 2), "top": (0, 1)}
"""View name -> the two world axes it shows (horizontal, vertical)."""
FORCE_ARROW_M_PER_N = 0.004
"""Length of the drawn force arrows per newton, in meters (100 N -> 0.4 m)."""


@dataclass(frozen=True)
class ShapeSamples:
    """One illustration geometry: surface points in its body frame B (M, 3), in meters."""

    body_name: str
    points_B: np.ndarray
    color: tuple


def _box_points(size) -> np.ndarray:
    half = 0.5 * np.asarray(size, dtype=float)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return signs * half


def _circle(radius: float, count: int) -> np.ndarray:
    angle = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)


def _cylinder_points(radius: float, length: float, count: int = 16) -> np.ndarray:
    ring = _circle(radius, count)
    top = np.column_stack([ring, np.full(count, 0.5 * length)])
    bottom = np.column_stack([ring, np.full(count, -0.5 * length)])
    return np.vstack([top, bottom])


def _sphere_points(radius: float, count: int = 12) -> np.ndarray:
    """Points on three great circles: their projection onto any coordinate plane
    contains that plane's great circle, so the hull is the sphere's outline."""
    ring = _circle(radius, count)
    zeros = np.zeros(count)
    return np.vstack([
        np.column_stack([ring[:, 0], ring[:, 1], zeros]),
        np.column_stack([ring[:, 0], zeros, ring[:, 1]]),
        np.column_stack([zeros, ring[:, 0], ring[:, 1]]),
    ])


def shape_points(shape) -> np.ndarray:
    """Surface sample points (M, 3) of a Drake Box, Cylinder, Sphere or Capsule in its
    geometry frame, in meters; raises ConfigError for other shapes."""
    from pydrake.geometry import Box, Capsule, Cylinder, Sphere

    if isinstance(shape, Box):
        return _box_points(shape.size())
    if isinstance(shape, Cylinder):
        return _cylinder_points(shape.radius(), shape.length())
    if isinstance(shape, Sphere):
        return _sphere_points(shape.radius())
    if isinstance(shape, Capsule):
        spheres = _sphere_points(shape.radius())
        offset = np.array([0.0, 0.0, 0.5 * shape.length()])
        return np.vstack([spheres + offset, spheres - offset])
    raise ConfigError(f"shape {type(shape).__name__} is not drawable (box, cylinder, sphere)")


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """The convex hull (H, 2) of planar points, counter-clockwise (Andrew's monotone chain).

    Collinear points on the hull are dropped; fewer than three distinct points come back
    as they are.
    """
    points = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)
    if len(points) < 3:
        return points

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in points:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in points[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


class RobotSilhouettes:
    """Poses the humanoid's illustration geometries from ``q`` and projects them.

    Args:
        min_size_m: geometries whose largest dimension is below this (the sole-corner
            markers) are skipped, in meters.
    """

    def __init__(self, min_size_m: float = 0.02):
        from pydrake.geometry import Role, SceneGraph
        from pydrake.multibody.plant import MultibodyPlant
        from pydrake.systems.framework import DiagramBuilder

        from drake_handmpc.stations import humanoid

        require_positive("min_size_m", min_size_m)
        builder = DiagramBuilder()
        plant = builder.AddSystem(MultibodyPlant(0.0))
        scene_graph = builder.AddSystem(SceneGraph())
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        instance = humanoid.add_humanoid(plant, scene_graph)
        plant.Finalize()
        inspector = scene_graph.model_inspector()
        shapes = []
        for index in plant.GetBodyIndices(instance):
            body = plant.get_body(index)
            frame_id = plant.GetBodyFrameIdOrThrow(index)
            for geometry_id in inspector.GetGeometries(frame_id, Role.kIllustration):
                points_G = shape_points(inspector.GetShape(geometry_id))
                if np.ptp(points_G, axis=0).max() < min_size_m:
                    continue
                X_BG = inspector.GetPoseInFrame(geometry_id)
                points_B = (X_BG.rotation().matrix() @ points_G.T).T + X_BG.translation()
                properties = inspector.GetIllustrationProperties(geometry_id)
                color = (0.6, 0.6, 0.65, 1.0)
                if properties is not None and properties.HasProperty("phong", "diffuse"):
                    rgba = properties.GetProperty("phong", "diffuse")
                    color = (rgba.r(), rgba.g(), rgba.b(), 1.0)
                shapes.append(ShapeSamples(body.name(), points_B, color))
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._bodies = [plant.GetBodyByName(s.body_name, instance) for s in shapes]
        self.shapes = tuple(shapes)
        self.num_positions = plant.num_positions()

    def world_points(self, q) -> list[np.ndarray]:
        """Per shape, its sample points (M, 3) in world, in meters, at positions ``q``."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.num_positions,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"q of shape {q.shape} must be finite with {self.num_positions} "
                              "entries (the humanoid's positions)")
        self._plant.SetPositions(self._context, q)
        result = []
        for shape, body in zip(self.shapes, self._bodies, strict=True):
            X_WB = self._plant.EvalBodyPoseInWorld(self._context, body)
            result.append((X_WB.rotation().matrix() @ shape.points_B.T).T + X_WB.translation())
        return result

    def silhouettes(self, q, view: str) -> list[np.ndarray]:
        """Per shape, its outline (H, 2) in the ``view`` plane (see VIEWS), in meters."""
        if view not in VIEWS:
            raise ConfigError(f"view={view!r} must be one of {sorted(VIEWS)}")
        axes = list(VIEWS[view])
        return [convex_hull_2d(points[:, axes]) for points in self.world_points(q)]


def robot_silhouettes(q, view: str = "front") -> list[np.ndarray]:
    """Outlines of the humanoid's shapes at ``q`` in one view (a convenience wrapper)."""
    return RobotSilhouettes().silhouettes(q, view)


def frame_indices(times_s, fps: float) -> np.ndarray:
    """Indices of the log samples closest to a ``fps`` frame clock, in order, unique."""
    times_s = np.asarray(times_s, dtype=float)
    require_positive("fps", fps)
    if times_s.size == 0:
        return np.zeros(0, dtype=int)
    clock = np.arange(times_s[0], times_s[-1] + 1e-9, 1.0 / fps)
    after = np.clip(np.searchsorted(times_s, clock), 0, len(times_s) - 1)
    before = np.clip(after - 1, 0, len(times_s) - 1)
    nearer_before = np.abs(times_s[before] - clock) < np.abs(times_s[after] - clock)
    return np.unique(np.where(nearer_before, before, after))


def write_gif(log, scenario, path, *, fps: float = 12.0, dpi: int = 60,
              progress: bool = False) -> Path:
    """Renders the run into a GIF at ``path`` (Pillow); returns the path.

    Args:
        log: a :class:`drake_handmpc.running.run_log.SimulationLog` of the humanoid.
        scenario: the run's Scenario (wall, candidates, push).
        fps: frames per second of simulated time (the GIF plays in real time).
        dpi: resolution of the 8 x 4 inch frame (60: 480 x 240 pixels).
        progress: show a tqdm bar over the frames.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    robot = RobotSilhouettes()
    q = np.asarray(log.q, dtype=float)
    if q.ndim != 2 or q.shape[1] != robot.num_positions:
        raise ConfigError(f"log.q of shape {q.shape} does not match the humanoid "
                          f"({robot.num_positions} positions)")
    frames = [k for k in frame_indices(log.times_s, fps) if np.all(np.isfinite(q[k]))]
    if not frames:
        raise ConfigError("the log holds no finite configuration to animate")

    figure, axes = plt.subplots(1, 2, figsize=(8, 4))
    names = ("front", "top")
    environment = scenario.environment()
    center = np.asarray(log.com[frames[0], :2], dtype=float)
    limits = {
        "front": ((center[1] - 1.0, center[1] + 1.0), (-0.05, 1.8)),
        "top": ((center[0] - 0.9, center[0] + 0.9), (center[1] - 0.9, center[1] + 0.9)),
    }
    for axis, name in zip(axes, names, strict=True):
        h, v = VIEWS[name]
        axis.set_xlim(*limits[name][0])
        axis.set_ylim(*limits[name][1])
        axis.set_aspect("equal")
        axis.set_xlabel("xyz"[h] + " [m]")
        axis.set_ylabel("xyz"[v] + " [m]")
        axis.set_title(f"{name} view", fontsize=9)
        axis.tick_params(labelsize=7)
        if name == "front":
            axis.axhline(0.0, color="0.4", lw=1)
        _draw_surfaces(axis, environment, h, v)
    patches = {name: [] for name in names}
    for axis, name in zip(axes, names, strict=True):
        for shape in robot.shapes:
            patch = Polygon(np.zeros((3, 2)), closed=True, fc=shape.color, ec="0.2", lw=0.4,
                            alpha=0.9)
            axis.add_patch(patch)
            patches[name].append(patch)
    force_lines = {name: axis.plot([], [], color="tab:red", lw=2)[0]
                   for axis, name in zip(axes, names, strict=True)}
    push_lines = {name: axis.plot([], [], color="tab:purple", lw=2)[0]
                  for axis, name in zip(axes, names, strict=True)}
    chosen_marks = {name: axis.plot([], [], "o", ms=7, mfc="none", mec="tab:green", mew=2)[0]
                    for axis, name in zip(axes, names, strict=True)}
    title = figure.suptitle("", fontsize=9)
    candidates_W = np.array([c.position for c in environment.contact_candidates()]).reshape(
        -1, 3)
    push_force = np.asarray(scenario.push.force_vector(), dtype=float)
    modes = ("idle", "reaching", "in contact", "releasing")
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(frames), desc="animation", unit="frame", leave=False)

    def update(frame_number):
        k = frames[frame_number]
        points = robot.world_points(q[k])
        palm = np.asarray(log.palm_position[k], dtype=float)
        force = np.nan_to_num(np.asarray(log.hand_force_measured[k], dtype=float))
        t = float(log.times_s[k])
        pushing = (scenario.push.force_n > 0.0
                   and scenario.push.start_s <= t < scenario.push.start_s
                   + scenario.push.duration_s)
        torso = np.asarray(log.com[k, :3], dtype=float) + np.array([0.0, 0.0, 0.45])
        chosen = int(round(log.chosen_contact[k])) if len(log.chosen_contact) > k else -1
        for name in names:
            h, v = VIEWS[name]
            for patch, world in zip(patches[name], points, strict=True):
                patch.set_xy(convex_hull_2d(world[:, [h, v]]))
            tip = palm + FORCE_ARROW_M_PER_N * force
            force_lines[name].set_data([palm[h], tip[h]], [palm[v], tip[v]])
            if pushing:
                tail = torso - FORCE_ARROW_M_PER_N * push_force
                push_lines[name].set_data([tail[h], torso[h]], [tail[v], torso[v]])
            else:
                push_lines[name].set_data([], [])
            if 0 <= chosen < len(candidates_W):
                chosen_marks[name].set_data([candidates_W[chosen, h]], [candidates_W[chosen, v]])
            else:
                chosen_marks[name].set_data([], [])
        mode = int(round(log.hand_mode[k])) if len(log.hand_mode) > k else 0
        title.set_text(f"{scenario.name}  t = {t:4.2f} s   hand: {modes[mode % 4]}"
                       f"   |f| = {np.linalg.norm(force):5.1f} N"
                       + ("   PUSH" if pushing else ""))
        if bar is not None:
            bar.update(1)
        return []

    figure.tight_layout(rect=(0, 0, 1, 0.93))
    dynamic = ([patch for name in names for patch in patches[name]]
               + list(force_lines.values()) + list(push_lines.values())
               + list(chosen_marks.values()))
    for artist in dynamic + [title]:
        artist.set_animated(True)
    # Blitting: the axes, ticks and wall are drawn once; each frame restores that
    # background and draws only the moving artists (10x faster than redrawing the figure).
    figure.set_dpi(dpi)
    canvas = figure.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(figure.bbox)
    images = []
    try:
        for frame_number in range(len(frames)):
            update(frame_number)
            canvas.restore_region(background)
            for artist in dynamic:
                artist.axes.draw_artist(artist)
            figure.draw_artist(title)
            canvas.blit(figure.bbox)
            rgba = np.asarray(canvas.buffer_rgba())
            images.append(Image.fromarray(rgba[:, :, :3].copy()).quantize(
                colors=64, method=Image.Quantize.MEDIANCUT))
    finally:
        plt.close(figure)
        if bar is not None:
            bar.close()
    images[0].save(path, save_all=True, append_images=images[1:],
                   duration=round(1000.0 / fps), loop=0, optimize=True)
    return path


def _draw_surfaces(axis, environment, h: int, v: int) -> None:
    """Every surface's boxes and candidate points, projected onto the view's axes."""
    from matplotlib.patches import Polygon

    for box in environment.visual_boxes():
        axis.add_patch(Polygon(convex_hull_2d(box.corners_W()[:, [h, v]]), closed=True,
                               fc=box.color, ec="0.4", lw=0.8))
    for candidate in environment.contact_candidates():
        p = candidate.position
        axis.plot(p[h], p[v], "s", color="tab:green", ms=3)
