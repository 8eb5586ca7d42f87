"""``footsteps.png``: where the humanoid's feet landed, seen from above and against time.

Left, the top view: the sole rectangle at every touchdown (the humanoid's real sole
corners, :data:`drake_handmpc.stations.humanoid.SOLE_CORNERS_IN_SOLE`, posed by the plant's
forward kinematics at the logged positions), numbered in landing order, the planned
footsteps, the CoM path, the scenario's surfaces (the wall) and their no-step lines (the
MPC keeps footstep centres on the robot's side of each). Right, the lateral coordinate
of each sole against time, with the same lines: in a walk in place the top view stacks
every step of a foot on one spot, the time axis pulls them apart.

:func:`sole_touchdowns` is the data (tested against hand-posed soles);
:func:`write_footsteps_figure` draws it. Nothing is printed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_handmpc.core.errors import ConfigError

STANCE_HEIGHT_M = 0.005
"""A sole lower than this above the ground is down, in meters."""
SETTLE_S = 0.05
"""A touchdown's sole is drawn where it is this long after it first came down, s (the
foot has settled; the footstep error is judged at the same delay)."""
SIDE_NAMES = ("left", "right")
SIDE_COLORS = ("tab:blue", "tab:red")


@dataclass(frozen=True)
class SoleTouchdown:
    """One foot landing: ``time_s`` (first sample down), ``side`` (0 left, 1 right),
    ``corners_W`` (4, 2) the sole rectangle's corners in world xy, m, counter-clockwise,
    and ``center_W`` (2,) the sole centre, m."""

    time_s: float
    side: int
    corners_W: np.ndarray
    center_W: np.ndarray


def sole_touchdowns(log) -> list[SoleTouchdown]:
    """Every touchdown of a humanoid log, in time order (the initial stance counts as a
    touchdown at the first sample).

    A sole is down while its logged height is below :data:`STANCE_HEIGHT_M`; its pose is
    taken :data:`SETTLE_S` after it came down (or at its last sample down, if sooner)
    from the plant's forward kinematics at ``log.q``. Raises ConfigError when ``log.q``
    does not have the humanoid's positions.
    """
    from drake_handmpc.stations import humanoid

    times = np.asarray(log.times_s, dtype=float)
    q = np.asarray(log.q, dtype=float)
    soles = np.asarray(log.sole_positions, dtype=float).reshape(len(times), 2, 3)
    plant, context, instance = humanoid.kinematics_plant()
    if q.ndim != 2 or q.shape != (len(times), plant.num_positions()):
        raise ConfigError(f"log.q of shape {q.shape} does not match the humanoid "
                          f"({len(times)} samples x {plant.num_positions()} positions)")
    frames = [plant.GetFrameByName(f"{side}_sole", instance) for side in SIDE_NAMES]
    corners_S = humanoid.SOLE_CORNERS_IN_SOLE
    found = []
    for side in (0, 1):
        down = soles[:, side, 2] < STANCE_HEIGHT_M
        starts = np.flatnonzero(down & ~np.concatenate([[False], down[:-1]]))
        for start in starts:
            stop = start
            while stop + 1 < len(times) and down[stop + 1]:
                stop += 1
            settled = int(np.searchsorted(times, times[start] + SETTLE_S - 1e-9))
            k = min(settled, stop)
            if not np.all(np.isfinite(q[k])):
                continue
            plant.SetPositions(context, q[k])
            X_WS = frames[side].CalcPoseInWorld(context)
            corners = (X_WS.rotation().matrix() @ corners_S.T).T + X_WS.translation()
            found.append(SoleTouchdown(float(times[start]), side, corners[:, :2].copy(),
                                       X_WS.translation()[:2].copy()))
    return sorted(found, key=lambda touchdown: (touchdown.time_s, touchdown.side))


def no_step_segments(scenario, limits) -> list[tuple[np.ndarray, np.ndarray]]:
    """(p0, p1) end points in world xy (m) of every no-step line of the scenario's
    surfaces clipped to the box ``limits`` = ((x0, x1), (y0, y1)); a line is
    ``n . p = offset`` of a :class:`~drake_handmpc.walking.plan.NoStepHalfPlane`."""
    (x0, x1), (y0, y1) = limits
    segments = []
    for plane in scenario.environment().no_step_half_planes():
        if plane is None:
            continue
        n = np.asarray(plane.normal_xy, dtype=float)
        along = np.array([-n[1], n[0]])
        base = n * plane.offset_m
        # Clip the parametric line base + s along to the box.
        low, high = -np.inf, np.inf
        for axis, (lo, hi) in enumerate(((x0, x1), (y0, y1))):
            if abs(along[axis]) < 1e-12:
                if not lo <= base[axis] <= hi:
                    low, high = 1.0, 0.0
                continue
            s0, s1 = sorted(((lo - base[axis]) / along[axis], (hi - base[axis]) / along[axis]))
            low, high = max(low, s0), min(high, s1)
        if low < high:
            segments.append((base + low * along, base + high * along))
    return segments


def write_footsteps_figure(log, path, scenario=None, planned=None, title: str = "") -> Path:
    """Writes ``footsteps.png`` (see the module docstring) at ``path``; returns it.

    Args:
        log: a humanoid :class:`~drake_handmpc.running.run_log.SimulationLog` (up to the fall).
        scenario: its Scenario, for the surfaces and their no-step lines (None: none).
        planned: (K, 2) planned footstep centres in world xy, m, or None.
        title: appended to the top view's title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    from drake_handmpc.rendering.animation import convex_hull_2d

    path = Path(path)
    touchdowns = sole_touchdowns(log)
    times = np.asarray(log.times_s, dtype=float)
    soles = np.asarray(log.sole_positions, dtype=float).reshape(len(times), 2, 3)
    com = np.asarray(log.com, dtype=float)[:, :2]
    figure, (top, side_view) = plt.subplots(1, 2, figsize=(11, 6.2),
                                            gridspec_kw={"width_ratios": [1.0, 1.25]})
    points = [com[np.all(np.isfinite(com), axis=1)]]
    points += [td.corners_W for td in touchdowns]
    points = np.vstack([p for p in points if len(p)]) if any(len(p) for p in points) else \
        np.zeros((1, 2))
    boxes = [] if scenario is None else scenario.environment().visual_boxes()
    faces = [] if scenario is None else scenario.environment().faces_W()
    # The view: the feet and the CoM, stretched to take in the faces of the surfaces
    # (the wall's robot-facing side) plus a margin behind them.
    extent = [points.min(axis=0) - 0.08, points.max(axis=0) + 0.08]
    for p_WF, n_W in faces:
        face = np.asarray(p_WF, dtype=float)[:2] - 0.08 * np.asarray(n_W, dtype=float)[:2]
        extent[0] = np.minimum(extent[0], face)
        extent[1] = np.maximum(extent[1], face)
    centre = 0.5 * (extent[0] + extent[1])
    half = 0.5 * (extent[1] - extent[0])
    half[0] = max(half[0], 0.6 * half[1], 0.25)
    limits = ((centre[0] - half[0], centre[0] + half[0]),
              (centre[1] - half[1], centre[1] + half[1]))
    for box in boxes:
        outline = convex_hull_2d(box.corners_W()[:, :2])
        top.add_patch(Polygon(outline, closed=True, fc=(0.93, 0.88, 0.80), ec="0.35", lw=1.0,
                              hatch="xx", label="wall (surface)" if box is boxes[0] else None))
    segments = no_step_segments(scenario, limits) if scenario is not None else []
    clearance = None
    if scenario is not None and scenario.surfaces:
        clearance = getattr(scenario.surfaces[0], "foot_clearance_m", None)
    line_label = "no-step line: sole centres stay on the robot's side" + (
        f",\n{clearance:.2f} m from the wall face" if clearance is not None else "")
    for number, (p0, p1) in enumerate(segments):
        top.plot([p0[0], p1[0]], [p0[1], p1[1]], color="tab:orange", ls="--", lw=1.6,
                 label=line_label if number == 0 else None)
    top.plot(com[:, 0], com[:, 1], color="k", lw=1.0, label="CoM")
    for side in (0, 1):
        top.plot(soles[:, side, 0], soles[:, side, 1], color=SIDE_COLORS[side], lw=0.6,
                 alpha=0.6)
    shown = set()
    for number, touchdown in enumerate(touchdowns, start=1):
        color = SIDE_COLORS[touchdown.side]
        label = None
        if touchdown.side not in shown:
            label = f"{SIDE_NAMES[touchdown.side]} sole at touchdown"
            shown.add(touchdown.side)
        top.add_patch(Polygon(touchdown.corners_W, closed=True, fc=color, alpha=0.18,
                              ec=color, lw=1.2, label=label))
        # Repeated touchdowns on one spot: stagger their numbers along the foot.
        repeats = sum(np.linalg.norm(other.center_W - touchdown.center_W) < 0.03
                      for other in touchdowns[: number - 1])
        offset = np.array([-0.07 + 0.045 * (repeats % 4), 0.0])
        top.text(*(touchdown.center_W + offset), str(number), color=color, fontsize=8,
                 ha="center", va="center", fontweight="bold")
    if planned is not None and len(planned):
        planned = np.asarray(planned, dtype=float).reshape(-1, 2)
        top.plot(planned[:, 0], planned[:, 1], "kx", ms=8, label="planned footsteps")
    top.set_xlim(*limits[0])
    top.set_ylim(*limits[1])
    top.set_aspect("equal", adjustable="box")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("top view, soles numbered in landing order" + title, fontsize=9)
    top.grid(True, alpha=0.3)
    top.legend(loc="upper center", bbox_to_anchor=(0.5, -0.11), fontsize=7, ncol=2)

    axis = 1  # the lateral coordinate: the wall's normal for the shipped scenarios
    if faces:
        axis = int(np.argmax(np.abs(np.asarray(faces[0][1], dtype=float)[:2])))
    name = "xy"[axis]
    for side in (0, 1):
        down = soles[:, side, 2] < STANCE_HEIGHT_M
        side_view.plot(times, soles[:, side, axis], color=SIDE_COLORS[side], lw=0.8,
                       alpha=0.5)
        side_view.plot(times[down], soles[down, side, axis], ".", color=SIDE_COLORS[side],
                       ms=2.5, label=f"{SIDE_NAMES[side]} sole (dots: down)")
    for number, touchdown in enumerate(touchdowns, start=1):
        side_view.annotate(str(number), (touchdown.time_s, touchdown.center_W[axis]),
                           textcoords="offset points", xytext=(0, 6), fontsize=7,
                           color=SIDE_COLORS[touchdown.side], ha="center")
    side_view.plot(times, com[:, axis], color="k", lw=1.0, label="CoM")
    for p_WF, n_W in faces:
        n = np.asarray(n_W, dtype=float)
        if abs(n[axis]) > 0.7:
            side_view.axhline(float(p_WF[axis]), color="0.3", lw=2.0, label="wall face")
    for number, (p0, p1) in enumerate(segments):
        if abs(p0[axis] - p1[axis]) < 1e-9:
            side_view.axhline(float(p0[axis]), color="tab:orange", ls="--", lw=1.4,
                              label="no-step line" if number == 0 else None)
    side_view.set_xlabel("time [s]")
    side_view.set_ylabel(f"{name} [m]")
    side_view.set_title(f"sole {name} against time, touchdowns numbered", fontsize=9)
    side_view.grid(True, alpha=0.3)
    side_view.legend(loc="best", fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
