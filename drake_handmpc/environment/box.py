"""A box: a block welded anywhere (a crate, a table, a shelf), with hand-contact
candidates anywhere on its surface (its front face, its top, the edge between them).

The box frame A has its origin at the middle of the bottom edge of the robot-facing face,
+x_A the face's outward normal (toward the robot), +z_A up; the box occupies
-depth <= x_A <= 0, |y_A| <= width / 2, 0 <= z_A <= height. ``position_m`` (x, y, z in W)
and ``yaw_rad`` place A in W; z = 0 stands it on the ground. Feet keep
``foot_clearance_m`` from the plane of the front face.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the field types at run time.
import typing
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.environment.surface import (
    FOOT_CLEARANCE_M,
    SurfaceBox,
    add_welded_body,
    candidate_markers,
    face_half_plane,
    register_surface,
    rigid_properties,
    surface_friction,
    yaw_rotation,
)
from drake_handmpc.environment.wall import CandidateConfig, validate_name
from drake_handmpc.errors import ConfigError
from drake_handmpc.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_positive,
)

BOX_SURFACE_TOLERANCE_M = 0.01
"""A box candidate lies at most this far from the box's surface, m."""
BOX_COLOR = (0.55, 0.45, 0.35, 0.8)


@register_surface
@dataclass
class BoxConfig:
    """A box welded to the world and the contact candidates on its surface (in A)."""

    kind: typing.ClassVar[str] = "box"
    # Unique among the scenario's surfaces; the plant body and model instance are named so.
    name: str = "box"
    # Origin of A (bottom of the robot-facing face, in its middle) in W: x, y, z in meters.
    position_m: list[float] = field(default_factory=lambda: [0.0, -0.6, 0.0])
    # Rotation of A about world z, in radians (pi/2: the front face looks along +y).
    yaw_rad: float = np.pi / 2
    # Box size: depth (along -x_A), width (along y_A), height (along z_A), in meters.
    size_m: list[float] = field(default_factory=lambda: [0.6, 1.2, 0.8])
    # Coulomb friction of the box against the hand in the simulation, dimensionless.
    friction_mu: float = 1.0
    # Footstep centres keep this distance from the front face's plane, in meters.
    foot_clearance_m: float = FOOT_CLEARANCE_M
    # The reduced model's CoM keeps this distance from the front face's plane, meters.
    body_clearance_m: float = 0.25
    # Points on the box in A; each normal must leave the box through the nearest face.
    candidates: list[CandidateConfig] = field(default_factory=list)

    def validate(self, prefix: str = "box") -> "BoxConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        validate_name(prefix, self.name)
        origin = require_finite_array(f"{prefix}.position_m", self.position_m, (3,))
        require_finite_scalar(f"{prefix}.yaw_rad", self.yaw_rad)
        size = require_finite_array(f"{prefix}.size_m", self.size_m, (3,))
        if np.any(size <= 0.0):
            raise ConfigError(f"{prefix}.size_m={self.size_m!r} must be > 0 in every axis")
        require_positive(f"{prefix}.friction_mu", self.friction_mu)
        require_nonnegative(f"{prefix}.foot_clearance_m", self.foot_clearance_m)
        require_nonnegative(f"{prefix}.body_clearance_m", self.body_clearance_m)
        if self.candidates and origin[2] + size[2] <= 0.0:
            raise ConfigError(f"{prefix}.position_m={self.position_m!r}: the box lies below "
                              "the ground; its candidates cannot be reached")
        names = set()
        centre = np.array([-0.5 * size[0], 0.0, 0.5 * size[2]])
        for index, candidate in enumerate(self.candidates):
            where = f"{prefix}.candidates[{index}]"
            candidate.validate(where)
            if candidate.name in names:
                raise ConfigError(f"{where}.name={candidate.name!r} is not unique")
            names.add(candidate.name)
            p_A = np.asarray(candidate.position_m, dtype=float)
            # Per axis: how far outside (+) or inside (-) each face pair the point lies.
            outside = np.abs(p_A - centre) - 0.5 * size
            distance = (float(np.max(outside)) if np.max(outside) <= 0.0
                        else float(np.linalg.norm(np.maximum(outside, 0.0))))
            if abs(distance) > BOX_SURFACE_TOLERANCE_M:
                raise ConfigError(
                    f"{where}.position_m={candidate.position_m!r} (candidate "
                    f"{candidate.name!r}) is {distance:+.3g} m from the box's surface; it must "
                    f"lie within {BOX_SURFACE_TOLERANCE_M} m of it")
            if (self.origin_W() + self.rotation_WA() @ p_A)[2] <= 0.0:
                raise ConfigError(f"{where}.position_m={candidate.position_m!r}: the point "
                                  "lies at or below the ground (z <= 0)")
            axis = int(np.argmax(outside))
            face_normal = np.zeros(3)
            face_normal[axis] = np.sign(p_A[axis] - centre[axis]) or 1.0
            normal = np.asarray(candidate.normal, dtype=float)
            if normal @ face_normal < 0.1 * np.linalg.norm(normal):
                raise ConfigError(
                    f"{where}.normal={candidate.normal!r} (candidate {candidate.name!r}) must "
                    f"point out of the box through its nearest face (outward normal "
                    f"{face_normal.tolist()} in A)")
            if candidate.surface_mu > 0.0:
                raise ConfigError(f"{where}.surface_mu={candidate.surface_mu!r}: a box "
                                  "candidate has the box's friction (leave it 0)")
        return self

    def rotation_WA(self) -> np.ndarray:
        """R_WA (3, 3) of the box frame."""
        return yaw_rotation(self.yaw_rad)

    def origin_W(self) -> np.ndarray:
        """p_WA (3,), m."""
        return np.asarray(self.position_m, dtype=float).copy()

    def face_W(self) -> tuple[np.ndarray, np.ndarray]:
        """The front face's origin and outward normal in W."""
        return self.origin_W(), self.rotation_WA()[:, 0]

    def contact_candidates(self) -> list:
        """The candidates in world (their normals rotated by R_WA)."""
        from drake_handmpc.contacts import ContactCandidate

        R_WA = self.rotation_WA()
        return [ContactCandidate.from_normal(
            self.origin_W() + R_WA @ np.asarray(c.position_m, dtype=float),
            R_WA @ np.asarray(c.normal, dtype=float), c.mu, c.max_normal_force_n, c.name)
            for c in self.candidates]

    def no_step_half_planes(self) -> list:
        """Footstep centres keep ``foot_clearance_m`` in front of the front face."""
        return [face_half_plane(*self.face_W(), self.foot_clearance_m)]

    def body_half_planes(self) -> list:
        """The reduced model's CoM keeps ``body_clearance_m`` in front of the face."""
        return [face_half_plane(*self.face_W(), self.body_clearance_m)]

    def _box_A(self) -> tuple[np.ndarray, tuple[float, float, float]]:
        depth, width, height = (float(v) for v in self.size_m)
        return np.array([-0.5 * depth, 0.0, 0.5 * height]), (depth, width, height)

    def visual_boxes(self) -> list[SurfaceBox]:
        centre_A, size = self._box_A()
        R_WA = self.rotation_WA()
        return [SurfaceBox(self.name, R_WA, self.origin_W() + R_WA @ centre_A, size,
                           BOX_COLOR)]

    def add_to_plant(self, plant, hand_friction_mu: float) -> None:
        """Body ``name`` welded to world, one box collision and visual geometry, and a
        visual-only sphere per candidate."""
        from pydrake.geometry import Box
        from pydrake.math import RigidTransform, RotationMatrix

        body = add_welded_body(plant, self.name, RigidTransform(
            RotationMatrix(self.rotation_WA()), self.origin_W()))
        centre_A, size = self._box_A()
        X_AB = RigidTransform(centre_A)
        plant.RegisterCollisionGeometry(
            body, X_AB, Box(*size), f"{self.name}_collision",
            rigid_properties(surface_friction(hand_friction_mu, self.friction_mu)))
        plant.RegisterVisualGeometry(body, X_AB, Box(*size), f"{self.name}_visual",
                                     np.array(BOX_COLOR))
        candidate_markers(plant, body, [(c.name, c.position_m) for c in self.candidates])
