"""Keeping the elbows off the environment's surfaces: inequality rows of the whole-body QP.

The humanoid's upper arms and forearms have no collision geometry, so nothing in the
simulation stops an elbow entering a wall; while the palm reaches for a wall and pushes
on it, the hand-position task is met as well with the elbow swung out through the wall
as with it kept inside. These rows make the controller keep each point it is given (the
elbows, by default) a gap ``min_gap_m`` from every surface box, counted from the link's
surface (the point's radius).

For a point P at gap ``h = d(p_WP) - r - min_gap`` from a box (``d`` the signed
distance, positive outside), with ``n`` the gradient of ``d`` at P (the unit direction
from the box's nearest point to P; inside the box, the normal of the nearest face), the
row is the second-order barrier

    n^T (J_P vdot + Jdot_P v) >= -kd n^T J_P v - kp h,

i.e. ``h'' + kd h' + kp h >= 0`` to first order (the change of ``n`` along the motion is
left out: zero on a face, the curvature of an edge's distance there). With ``kd^2 >=
4 kp`` a gap that starts at or above the margin with ``h' >= 0`` stays there in the
linearized dynamics (``h' + a h`` with ``a`` a root of ``s^2 + kd s + kp`` cannot turn
negative, nor then ``h``); one that starts below is pushed back out. A row is
added only while ``h < activation_gap_m - min_gap_m``, nearest boxes first, at most
``MAX_BOXES_PER_POINT`` per point. Lengths in meters.

This is ours: the paper's controller (its Sec. V-C) has no such constraint.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from drake_handmpc.core.checks import flag, nonnegative, positive
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_finite_array, require_positive
from drake_handmpc.stations.arm_clearance import box_distance_and_gradient

MAX_BOXES_PER_POINT = 2
"""Boxes one point is kept from at once (a point near a box's edge has two faces)."""


@dataclasses.dataclass
class ArmClearanceConfig:
    """The elbow keep-off rows of the whole-body QP (ours; not in the paper)."""

    # Keep the clearance points (the elbows) off the surfaces.
    enabled: bool = flag(True)
    # The gap each point's link surface keeps from every surface box, m.
    min_gap_m: float = nonnegative(0.02)
    # A box's row enters the QP once the gap is below this, m (> min_gap_m).
    activation_gap_m: float = positive(0.15)
    # Barrier gains: gap'' + kd gap' + kp (gap - min_gap) >= 0, in 1/s^2 and 1/s.
    kp: float = positive(100.0)
    kd: float = positive(20.0)

    def validate_relations(self, prefix: str) -> None:
        """Raises ConfigError when the activation gap does not exceed the margin."""
        if not self.activation_gap_m > self.min_gap_m:
            raise ConfigError(
                f"{prefix}.activation_gap_m={self.activation_gap_m!r} must be > "
                f"{prefix}.min_gap_m={self.min_gap_m!r}")


@dataclasses.dataclass(frozen=True)
class ClearancePoint:
    """A point kept off the surfaces: ``body`` (a body name of the humanoid), its
    position ``p_BP`` (3,) in the body frame, m, and the link's radius there, m."""

    body: str
    p_BP: tuple
    radius_m: float


class ArmClearance:
    """The clearance rows of one controller: its points, the surfaces' boxes, the gains.

    Args:
        plant: the controller's finalized plant.
        points: :class:`ClearancePoint` sequence.
        boxes: the surfaces' :class:`~drake_handmpc.environment.surface.SurfaceBox` list
            (world, fixed).
        config: a validated :class:`ArmClearanceConfig`.
        model_instance: the humanoid's model instance (the points' bodies are its).
    """

    def __init__(self, plant, points, boxes, config: ArmClearanceConfig, model_instance):
        self._config = config
        self._frames = []
        self._p_BP = []
        self._radii = []
        for point in points:
            if not plant.HasBodyNamed(point.body, model_instance):
                raise ConfigError(f"clearance point body {point.body!r} is not in the plant")
            self._frames.append(plant.GetBodyByName(point.body, model_instance).body_frame())
            self._p_BP.append(require_finite_array("p_BP", point.p_BP, (3,)).reshape(3, 1))
            self._radii.append(require_positive("radius_m", point.radius_m))
        self._boxes = tuple(boxes)
        # For the per-tick screening in plain floats (a handful of small numpy calls cost
        # more than the arithmetic): each box's axes as rows, the centre's coordinates
        # along them and the half sizes.
        self._screen = []
        for box in self._boxes:
            R = np.asarray(box.R_WB, dtype=float)
            centre = np.asarray(box.p_WB, dtype=float) @ R
            half = 0.5 * np.asarray(box.size_m, dtype=float)
            self._screen.append(tuple(zip((tuple(axis) for axis in R.T),
                                          (float(c) for c in centre),
                                          (float(h) for h in half), strict=True)))
        self._world = plant.world_frame()
        self._p_B_floats = [tuple(float(c) for c in p_BP[:, 0]) for p_BP in self._p_BP]
        self.max_rows = len(self._frames) * min(len(self._boxes), MAX_BOXES_PER_POINT)

    def fill(self, plant, plant_context, v, J_out, lower_out) -> int:
        """Writes this tick's rows ``J_out[k] vdot >= lower_out[k]``; returns their count.

        ``plant_context`` holds this tick's state; ``v`` its velocities.
        """
        if not self.max_rows:
            return 0
        config = self._config
        activation = config.activation_gap_m
        # The points each box may be near (screened in plain floats), and their positions.
        points_near = [[] for _ in self._boxes]
        positions = {}
        for i, frame in enumerate(self._frames):
            (r0, r1, r2) = frame.CalcPoseInWorld(plant_context).GetAsMatrix34().tolist()
            bx, by, bz = self._p_B_floats[i]
            p = (r0[0] * bx + r0[1] * by + r0[2] * bz + r0[3],
                 r1[0] * bx + r1[1] * by + r1[2] * bz + r1[3],
                 r2[0] * bx + r2[1] * by + r2[2] * bz + r2[3])
            radius = self._radii[i]
            # A lower bound of the distance to each box: the largest excess of the
            # point's box coordinates over the half sizes (the distance itself inside;
            # outside, at most the distance).
            for j, box in enumerate(self._screen):
                if max(abs(a[0] * p[0] + a[1] * p[1] + a[2] * p[2] - c) - h
                       for a, c, h in box) - radius < activation:
                    points_near[j].append(i)
                    positions[i] = p
        if not positions:
            return 0
        # The exact gaps: one call per box for all its candidate points.
        near = {i: [] for i in positions}
        for j, indices in enumerate(points_near):
            if not indices:
                continue
            distances, normals = box_distance_and_gradient(
                [positions[i] for i in indices], self._boxes[j])
            for i, distance, normal in zip(indices, distances, normals, strict=True):
                gap = float(distance) - self._radii[i]
                if gap < activation:
                    near[i].append((gap, normal))
        world = self._world
        count = 0
        for i in sorted(near):
            if not near[i]:
                continue
            frame, p_BP = self._frames[i], self._p_BP[i]
            near[i].sort(key=lambda item: item[0])
            J = plant.CalcJacobianTranslationalVelocity(
                plant_context, JacobianWrtVariable.kV, frame, p_BP, world, world)
            Jdv = plant.CalcBiasTranslationalAcceleration(
                plant_context, JacobianWrtVariable.kV, frame, p_BP, world, world)[:, 0]
            velocity = J @ v
            for gap, normal in near[i][:MAX_BOXES_PER_POINT]:
                np.matmul(normal, J, out=J_out[count])
                h = gap - config.min_gap_m
                lower_out[count] = (-float(normal @ Jdv) - config.kd * float(normal @ velocity)
                                    - config.kp * h)
                count += 1
        return count
