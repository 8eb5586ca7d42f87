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

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_finite_scalar,
    require_positive,
)
from drake_handmpc.environment.surface import (
    FOOT_CLEARANCE_M,
    BoxSurface,
    candidate_markers,
    register_surface,
    surface_friction,
    validate_name,
    yaw_rotation,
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

    def validate(self, prefix: str = "candidate") -> "FacePointConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        validate_name(prefix, self.name)
        require_finite_array(f"{prefix}.position_m", self.position_m, (2,))
        require_positive(f"{prefix}.mu", self.mu)
        require_positive(f"{prefix}.max_normal_force_n", self.max_normal_force_n)
        return self


@register_surface
@dataclass
class PanelConfig(BoxSurface):
    """A thin plate welded to the world at any inclination, and candidates on its face."""

    kind: typing.ClassVar[str] = "panel"
    color: typing.ClassVar[tuple[float, float, float, float]] = PANEL_COLOR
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
    # Both plants' walking MPCs keep the planned CoM this far (plus mpc.body_keep_out_margin_m)
    # from it, and the reduced model counts it closer as a fall, meters.
    body_clearance_m: float = 0.25
    candidates: list[FacePointConfig] = field(default_factory=list)

    def validate(self, prefix: str = "panel") -> "PanelConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        _, size = self._validate_body(prefix, 3)
        tilt = require_finite_scalar(f"{prefix}.tilt_rad", self.tilt_rad)
        if not abs(tilt) < 0.5 * math.pi:
            raise ConfigError(f"{prefix}.tilt_rad={self.tilt_rad!r} must lie in (-pi/2, pi/2) "
                              "(beyond, the face turns away from the robot)")
        for where, candidate in self._validated_candidates(prefix):
            u, v = (float(x) for x in candidate.position_m)
            if abs(u) > 0.5 * size[1] or abs(v) > 0.5 * size[2]:
                raise ConfigError(
                    f"{where}.position_m={candidate.position_m!r} must lie on the face: "
                    f"|y_A| <= {0.5 * size[1]!r} m and |z_A| <= {0.5 * size[2]!r} m")
            if self.candidate_position_W(candidate)[2] <= 0.0:
                raise ConfigError(f"{where}.position_m={candidate.position_m!r}: the point "
                                  "lies at or below the ground (z <= 0)")
        return self

    def rotation_WA(self) -> np.ndarray:
        """R_WA (3, 3): the yaw, then the tilt about y_A (the face normal x_A gains
        +z for a positive tilt)."""
        c, s = math.cos(self.tilt_rad), math.sin(self.tilt_rad)
        tilt = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
        return yaw_rotation(self.yaw_rad) @ tilt

    def origin_W(self) -> np.ndarray:
        """p_WA (3,), m: the face centre."""
        return np.asarray(self.position_m, dtype=float).copy()

    def candidate_position_W(self, candidate: FacePointConfig) -> np.ndarray:
        """p_WC (3,) in meters of a candidate ``(y_A, z_A)`` on the face."""
        u, v = (float(x) for x in candidate.position_m)
        return np.asarray(self.position_m, dtype=float) + self.rotation_WA() @ np.array(
            [0.0, u, v])

    def candidate_normal_W(self, candidate: FacePointConfig) -> np.ndarray:
        """The face's unit outward normal (3,) in world, every candidate's."""
        return self.rotation_WA()[:, 0]

    def _box_A(self) -> tuple[np.ndarray, tuple[float, float, float]]:
        thickness, width, height = (float(v) for v in self.size_m)
        return np.array([-0.5 * thickness, 0.0, 0.0]), (thickness, width, height)

    def add_to_plant(self, plant, hand_friction_mu: float) -> None:
        """Body ``name`` welded at the face centre, the plate as collision and visual
        geometry, and a visual-only sphere per candidate."""
        body = self._add_body(plant, surface_friction(hand_friction_mu, self.friction_mu))
        candidate_markers(plant, body, [(c.name, [0.0, *c.position_m])
                                        for c in self.candidates])
