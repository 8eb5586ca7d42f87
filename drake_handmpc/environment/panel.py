"""A tilted panel: a thin plate held at any height and inclination (a sloped board, a
lectern top), with hand-contact candidates on its face.

The panel frame A has its origin at the centre of the robot-facing face, +x_A the face's
outward normal, +y_A along the face horizontally, +z_A up the face. ``yaw_rad`` turns A
about world z and ``tilt_rad`` then tips the face about y_A: 0 is vertical, positive turns
the face upward (the normal gains a +z part). Candidates are given on the face as
``(y_A, z_A)``; their normal is the face's.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the field types at run time.
import math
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
from drake_handmpc.environment.wall import validate_name
from drake_handmpc.errors import ConfigError
from drake_handmpc.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_positive,
)

PANEL_COLOR = (0.45, 0.6, 0.75, 0.8)


@dataclass
class FacePointConfig:
    """A hand-contact candidate on a flat face, in the face's own coordinates."""

    name: str = "candidate"
    # (y_A, z_A) on the face, in meters from its centre.
    position_m: list[float] = field(default_factory=lambda: [0.0, 0.0])
    # Friction coefficient the planner assumes, dimensionless.
    mu: float = 1.0
    # Largest normal force the planner may ask for, in newtons.
    max_normal_force_n: float = 200.0


@register_surface
@dataclass
class PanelConfig:
    """A thin plate welded to the world at any inclination, and candidates on its face."""

    kind: typing.ClassVar[str] = "panel"
    # Unique among the scenario's surfaces; the plant body and model instance are named so.
    name: str = "panel"
    # Centre of the robot-facing face in W: x, y, z in meters.
    position_m: list[float] = field(default_factory=lambda: [0.0, -0.6, 1.0])
    # Rotation about world z, then the face's tilt about y_A, in radians.
    yaw_rad: float = math.pi / 2
    tilt_rad: float = 0.0
    # Plate size: thickness (along -x_A), width (along y_A), height (along z_A), meters.
    size_m: list[float] = field(default_factory=lambda: [0.03, 1.0, 0.8])
    # Coulomb friction of the face against the hand in the simulation, dimensionless.
    friction_mu: float = 1.0
    # Footstep centres keep this distance from the face's vertical projection, meters.
    foot_clearance_m: float = FOOT_CLEARANCE_M
    # The reduced model's CoM keeps this distance from it, meters.
    body_clearance_m: float = 0.25
    candidates: list[FacePointConfig] = field(default_factory=list)

    def validate(self, prefix: str = "panel") -> "PanelConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        validate_name(prefix, self.name)
        require_finite_array(f"{prefix}.position_m", self.position_m, (3,))
        require_finite_scalar(f"{prefix}.yaw_rad", self.yaw_rad)
        tilt = require_finite_scalar(f"{prefix}.tilt_rad", self.tilt_rad)
        if not abs(tilt) < 0.5 * math.pi:
            raise ConfigError(f"{prefix}.tilt_rad={self.tilt_rad!r} must lie in (-pi/2, pi/2) "
                              "(beyond, the face turns away from the robot)")
        size = require_finite_array(f"{prefix}.size_m", self.size_m, (3,))
        if np.any(size <= 0.0):
            raise ConfigError(f"{prefix}.size_m={self.size_m!r} must be > 0 in every axis")
        require_positive(f"{prefix}.friction_mu", self.friction_mu)
        require_nonnegative(f"{prefix}.foot_clearance_m", self.foot_clearance_m)
        require_nonnegative(f"{prefix}.body_clearance_m", self.body_clearance_m)
        names = set()
        for index, candidate in enumerate(self.candidates):
            where = f"{prefix}.candidates[{index}]"
            validate_name(where, candidate.name)
            if candidate.name in names:
                raise ConfigError(f"{where}.name={candidate.name!r} is not unique")
            names.add(candidate.name)
            u, v = require_finite_array(f"{where}.position_m", candidate.position_m, (2,))
            if abs(u) > 0.5 * size[1] or abs(v) > 0.5 * size[2]:
                raise ConfigError(
                    f"{where}.position_m={candidate.position_m!r} must lie on the face: "
                    f"|y_A| <= {0.5 * size[1]!r} m and |z_A| <= {0.5 * size[2]!r} m")
            if self._point_W(candidate)[2] <= 0.0:
                raise ConfigError(f"{where}.position_m={candidate.position_m!r}: the point "
                                  "lies at or below the ground (z <= 0)")
            require_positive(f"{where}.mu", candidate.mu)
            require_positive(f"{where}.max_normal_force_n", candidate.max_normal_force_n)
        return self

    def rotation_WA(self) -> np.ndarray:
        """R_WA (3, 3): the yaw, then the tilt about y_A (the face normal x_A gains
        +z for a positive tilt)."""
        c, s = math.cos(self.tilt_rad), math.sin(self.tilt_rad)
        tilt = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
        return yaw_rotation(self.yaw_rad) @ tilt

    def _point_W(self, candidate: FacePointConfig) -> np.ndarray:
        u, v = (float(x) for x in candidate.position_m)
        return np.asarray(self.position_m, dtype=float) + self.rotation_WA() @ np.array(
            [0.0, u, v])

    def face_W(self) -> tuple[np.ndarray, np.ndarray]:
        """The face centre and its outward normal in W."""
        return np.asarray(self.position_m, dtype=float).copy(), self.rotation_WA()[:, 0]

    def contact_candidates(self) -> list:
        """The candidates in world, each with the face's normal."""
        from drake_handmpc.contacts import ContactCandidate

        normal = self.rotation_WA()[:, 0]
        return [ContactCandidate.from_normal(self._point_W(c), normal, c.mu,
                                             c.max_normal_force_n, c.name)
                for c in self.candidates]

    def no_step_half_planes(self) -> list:
        """Footstep centres keep ``foot_clearance_m`` in front of the face's centre, along
        its normal's horizontal part (none for a face that looks straight up)."""
        plane = face_half_plane(*self.face_W(), self.foot_clearance_m)
        return [plane] if plane is not None else []

    def body_half_planes(self) -> list:
        plane = face_half_plane(*self.face_W(), self.body_clearance_m)
        return [plane] if plane is not None else []

    def visual_boxes(self) -> list[SurfaceBox]:
        R_WA = self.rotation_WA()
        size = tuple(float(v) for v in self.size_m)
        centre = np.asarray(self.position_m, dtype=float) + R_WA @ np.array(
            [-0.5 * size[0], 0.0, 0.0])
        return [SurfaceBox(self.name, R_WA, centre, size, PANEL_COLOR)]

    def add_to_plant(self, plant, hand_friction_mu: float) -> None:
        """Body ``name`` welded at the face centre, the plate as collision and visual
        geometry, and a visual-only sphere per candidate."""
        from pydrake.geometry import Box
        from pydrake.math import RigidTransform, RotationMatrix

        body = add_welded_body(plant, self.name, RigidTransform(
            RotationMatrix(self.rotation_WA()), np.asarray(self.position_m, dtype=float)))
        size = [float(v) for v in self.size_m]
        X_AB = RigidTransform([-0.5 * size[0], 0.0, 0.0])
        plant.RegisterCollisionGeometry(
            body, X_AB, Box(*size), f"{self.name}_collision",
            rigid_properties(surface_friction(hand_friction_mu, self.friction_mu)))
        plant.RegisterVisualGeometry(body, X_AB, Box(*size), f"{self.name}_visual",
                                     np.array(PANEL_COLOR))
        candidate_markers(plant, body, [(c.name, [0.0, *c.position_m])
                                        for c in self.candidates])
