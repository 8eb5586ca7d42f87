"""A surface kind added in one file: a handrail, a horizontal bar the hand pushes on.

Importing this file registers the kind ``handrail``; a scenario then declares
``surfaces: [{kind: handrail, ...}]`` and the plant, the planners and the drawings use it
with nothing else changed.

The rail frame A has its origin on the rail's axis at the middle of its length, +x_A
horizontal toward the robot, +y_A along the rail, +z_A up. A candidate at ``along_m`` is
the point of the bar's surface nearest the robot, its normal +x_A.
"""

import math
import typing
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.core.contacts import ContactCandidate
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_finite_array, require_positive
from drake_handmpc.environment import (
    SurfaceBox,
    add_welded_body,
    face_half_plane,
    register_surface,
    rigid_properties,
    surface_friction,
    yaw_rotation,
)


@dataclass
class RailPointConfig:
    """A candidate on the rail: its place along the rail (m), friction, force limit (N)."""

    name: str = "rail"
    along_m: float = 0.0
    mu: float = 0.8
    max_normal_force_n: float = 250.0


@register_surface
@dataclass
class HandrailConfig:
    """A round bar welded to the world, and the candidates along it."""

    kind: typing.ClassVar[str] = "handrail"
    name: str = "handrail"
    # Middle of the rail's axis in W (x, y, z), m; the rail runs along y_A.
    position_m: list[float] = field(default_factory=lambda: [0.0, -0.55, 1.0])
    # Rotation of A about world z, rad; pi/2 puts the robot at +y of the rail.
    yaw_rad: float = math.pi / 2
    length_m: float = 1.5
    radius_m: float = 0.02
    friction_mu: float = 1.0
    foot_clearance_m: float = 0.3
    body_clearance_m: float = 0.2
    candidates: list[RailPointConfig] = field(default_factory=list)

    def validate(self, prefix: str = "handrail") -> "HandrailConfig":
        centre = require_finite_array(f"{prefix}.position_m", self.position_m, (3,))
        if not centre[2] > self.radius_m:
            raise ConfigError(f"{prefix}.position_m={self.position_m!r} must hold the rail "
                              "above the ground")
        for name in ("length_m", "radius_m", "friction_mu"):
            require_positive(f"{prefix}.{name}", getattr(self, name))
        for index, candidate in enumerate(self.candidates):
            if abs(candidate.along_m) > 0.5 * self.length_m:
                raise ConfigError(f"{prefix}.candidates[{index}].along_m="
                                  f"{candidate.along_m!r} is off the rail")
        return self

    def _R_WA(self) -> np.ndarray:
        return yaw_rotation(self.yaw_rad)

    def face_W(self):
        R_WA = self._R_WA()
        return np.asarray(self.position_m, float) + self.radius_m * R_WA[:, 0], R_WA[:, 0]

    def contact_candidates(self) -> list:
        R_WA = self._R_WA()
        return [ContactCandidate.from_normal(
            np.asarray(self.position_m, float) + R_WA @ [self.radius_m, c.along_m, 0.0],
            R_WA[:, 0], c.mu, c.max_normal_force_n, c.name) for c in self.candidates]

    def no_step_half_planes(self) -> list:
        return [face_half_plane(*self.face_W(), self.foot_clearance_m)]

    def body_half_planes(self) -> list:
        return [face_half_plane(*self.face_W(), self.body_clearance_m)]

    def visual_boxes(self) -> list:
        side = 2.0 * self.radius_m
        return [SurfaceBox(self.name, self._R_WA(), np.asarray(self.position_m, float),
                           (side, self.length_m, side), (0.6, 0.6, 0.65, 1.0))]

    def add_to_plant(self, plant, hand_friction_mu: float) -> None:
        from pydrake.geometry import Cylinder
        from pydrake.math import RigidTransform, RotationMatrix

        body = add_welded_body(plant, self.name, RigidTransform(
            RotationMatrix(self._R_WA()), np.asarray(self.position_m, float)))
        X_AC = RigidTransform(RotationMatrix.MakeXRotation(math.pi / 2))  # axis along y_A
        bar = Cylinder(self.radius_m, self.length_m)
        plant.RegisterCollisionGeometry(
            body, X_AC, bar, f"{self.name}_collision",
            rigid_properties(surface_friction(hand_friction_mu, self.friction_mu),
                             resolution_hint_m=self.radius_m))
        plant.RegisterVisualGeometry(body, X_AC, bar, f"{self.name}_visual",
                                     np.array([0.6, 0.6, 0.65, 1.0]))
