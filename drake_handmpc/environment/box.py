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

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.environment.surface import (
    FOOT_CLEARANCE_M,
    BoxSurface,
    candidate_markers,
    register_surface,
    surface_friction,
)
from drake_handmpc.environment.wall import CandidateConfig

BOX_SURFACE_TOLERANCE_M = 0.01
"""A box candidate lies at most this far from the box's surface, m."""
BOX_COLOR = (0.55, 0.45, 0.35, 0.8)


@register_surface
@dataclass
class BoxConfig(BoxSurface):
    """A box welded to the world and the contact candidates on its surface (in A)."""

    kind: typing.ClassVar[str] = "box"
    color: typing.ClassVar[tuple[float, float, float, float]] = BOX_COLOR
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
    # Both plants' walking MPCs keep the planned CoM this far (plus mpc.body_keep_out_margin_m)
    # from the front face's plane, and the reduced model counts it closer as a fall, meters.
    body_clearance_m: float = 0.25
    # Points on the box in A; each normal must leave the box through the nearest face.
    candidates: list[CandidateConfig] = field(default_factory=list)

    def validate(self, prefix: str = "box") -> "BoxConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        origin, size = self._validate_body(prefix, 3)
        if self.candidates and origin[2] + size[2] <= 0.0:
            raise ConfigError(f"{prefix}.position_m={self.position_m!r}: the box lies below "
                              "the ground; its candidates cannot be reached")
        centre = np.array([-0.5 * size[0], 0.0, 0.5 * size[2]])
        for where, candidate in self._validated_candidates(prefix):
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

    def origin_W(self) -> np.ndarray:
        """p_WA (3,), m."""
        return np.asarray(self.position_m, dtype=float).copy()

    def candidate_normal_W(self, candidate: CandidateConfig) -> np.ndarray:
        """A candidate's outward normal (3,) in world, as long as given."""
        return self.rotation_WA() @ np.asarray(candidate.normal, dtype=float)

    def add_to_plant(self, plant, hand_friction_mu: float) -> None:
        """Body ``name`` welded to world, one box collision and visual geometry, and a
        visual-only sphere per candidate."""
        body = self._add_body(plant, surface_friction(hand_friction_mu, self.friction_mu))
        candidate_markers(plant, body, [(c.name, c.position_m) for c in self.candidates])
