"""The wall: a vertical box standing on the ground, with hand-contact candidates on its
robot-facing face (the paper's setting).

The wall frame A has its origin on the robot-facing face at ground level, +x_A the
outward normal (toward the robot), +z_A up; the box occupies -thickness <= x_A <= 0,
|y_A| <= width / 2, 0 <= z_A <= height. ``position_m`` (x, y in W) and ``yaw_rad`` place
A in W. A candidate whose normal is rotated from the face's, or that has a friction of its
own (``surface_mu``), gets a small box patch of its own.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the dataclass field types
# at run time and cannot evaluate string annotations.
import typing
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.core.contacts import rotation_from_normal
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_positive,
)
from drake_handmpc.environment.surface import (
    FOOT_CLEARANCE_M,
    BoxSurface,
    candidate_markers,
    register_surface,
    rigid_properties,
    surface_friction,
)


def _vector(name: str, value, size: int) -> np.ndarray:
    return require_finite_array(name, value, (size,))


@dataclass
class CandidateConfig:
    """One hand-contact candidate on a surface, given in the surface's frame A."""

    name: str = "candidate"
    # Contact point in the wall frame A, in meters; x_A = 0 lies on the surface.
    position_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])
    # Outward surface normal in A (toward the robot), any non-zero length; [1, 0, 0] is the
    # wall's own normal, a tilted one models a rotated surface patch.
    normal: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])
    # Friction coefficient the planner assumes, dimensionless (paper: 1).
    mu: float = 1.0
    # Simulated friction of the candidate's own surface patch against the hand,
    # dimensionless (the combined coefficient); 0 keeps the wall's surface. A candidate
    # with a rotated normal or a non-zero surface_mu gets a box patch (see WallConfig).
    surface_mu: float = 0.0
    # Largest normal force the planner may ask for, in newtons.
    max_normal_force_n: float = 200.0

    def validate(self, prefix: str = "candidate") -> "CandidateConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        if not self.name:
            raise ConfigError(f"{prefix}.name={self.name!r} must be a non-empty string")
        _vector(f"{prefix}.position_m", self.position_m, 3)
        normal = _vector(f"{prefix}.normal", self.normal, 3)
        if np.linalg.norm(normal) < 1e-9:
            raise ConfigError(f"{prefix}.normal={self.normal!r} must be a non-zero vector")
        require_positive(f"{prefix}.mu", self.mu)
        require_nonnegative(f"{prefix}.surface_mu", self.surface_mu)
        require_positive(f"{prefix}.max_normal_force_n", self.max_normal_force_n)
        return self


CANDIDATE_SURFACE_TOLERANCE_M = 0.01
"""A wall candidate's x_A (its distance from the wall surface) may be at most this, m."""
MIN_CANDIDATE_NORMAL_COSINE = 0.1
"""A candidate's normal must make less than ~84 deg with the wall's outward normal."""
PATCH_SIZE_M = (0.2, 0.3, 0.3)
"""A candidate's surface patch: depth along -normal (mostly hidden inside the wall), and
its face's two sides, in meters."""
WALL_COLOR = (0.75, 0.7, 0.6, 0.6)


@register_surface
@dataclass
class WallConfig(BoxSurface):
    """A vertical box welded to the world, and the contact candidates on its face."""

    kind: typing.ClassVar[str] = "wall"
    color: typing.ClassVar[tuple[float, float, float, float]] = WALL_COLOR
    # Unique among the scenario's surfaces; the plant body and model instance are named so.
    name: str = "wall"
    # Origin of the wall frame A (robot-facing surface, ground level) in W: x, y in meters.
    position_m: list[float] = field(default_factory=lambda: [0.0, -0.65])
    # Rotation of A about world z, in radians. pi/2 makes the wall face +y (robot at +y).
    yaw_rad: float = np.pi / 2
    # Box size: thickness (along x_A), width (along y_A), height, in meters.
    size_m: list[float] = field(default_factory=lambda: [0.1, 3.0, 2.0])
    # Coulomb friction of the wall surface in the simulation, dimensionless.
    friction_mu: float = 1.0
    # Footstep centres keep at least this distance from the wall surface, in meters.
    foot_clearance_m: float = FOOT_CLEARANCE_M
    # Both plants' walking MPCs keep the planned CoM this far (plus
    # mpc.body_keep_out_margin_m) from the face; the reduced model counts the CoM closer as
    # the trunk touching it (a fall); the humanoid's own contacts decide that for the
    # humanoid (its torso is 0.30 m wide), in meters.
    body_clearance_m: float = 0.25
    candidates: list[CandidateConfig] = field(default_factory=list)

    def validate(self, prefix: str = "wall") -> "WallConfig":
        """Raises ConfigError naming the first invalid field; returns self."""
        _, size = self._validate_body(prefix, 2)
        for where, candidate in self._validated_candidates(prefix):
            if candidate.surface_mu > 0.0 and not candidate.surface_mu < 2.0 * self.friction_mu:
                raise ConfigError(
                    f"{where}.surface_mu={candidate.surface_mu!r} must be "
                    f"< 2 x {prefix}.friction_mu={self.friction_mu!r} (the hand carries the "
                    "wall's friction; a patch cannot make the combined coefficient larger)")
            p_A = np.asarray(candidate.position_m, dtype=float)
            named = f"(candidate {candidate.name!r})"
            if not 0.0 < p_A[2] <= size[2]:
                raise ConfigError(
                    f"{where}.position_m={candidate.position_m!r} {named}: "
                    f"height must lie in (0, {size[2]}] m (on the wall)"
                )
            # A candidate with its own patch may stand proud of the wall as long as the
            # patch box (its outer face through the point) still reaches back into it.
            normal = np.asarray(candidate.normal, dtype=float)
            proud = (PATCH_SIZE_M[0] * normal[0] / np.linalg.norm(normal)
                     - CANDIDATE_SURFACE_TOLERANCE_M
                     if candidate_needs_patch(candidate) else CANDIDATE_SURFACE_TOLERANCE_M)
            if not -CANDIDATE_SURFACE_TOLERANCE_M <= p_A[0] <= max(proud,
                                                                   CANDIDATE_SURFACE_TOLERANCE_M):
                raise ConfigError(
                    f"{where}.position_m={candidate.position_m!r} {named}: x_A={p_A[0]!r} m "
                    f"must lie in [-{CANDIDATE_SURFACE_TOLERANCE_M}, "
                    f"{max(proud, CANDIDATE_SURFACE_TOLERANCE_M):.3g}] m "
                    "of the wall surface x_A = 0 (off the surface: a point in the air or "
                    "inside the wall)"
                )
            if abs(p_A[1]) > 0.5 * size[1]:
                raise ConfigError(
                    f"{where}.position_m={candidate.position_m!r} {named}: y_A={p_A[1]!r} m "
                    f"must lie within the wall's width, |y_A| <= {0.5 * size[1]!r} m (off the edge)"
                )
            if normal[0] < MIN_CANDIDATE_NORMAL_COSINE * np.linalg.norm(normal):
                raise ConfigError(
                    f"{where}.normal={candidate.normal!r} {named} must point out of the wall, "
                    f"toward the robot: its x_A component must be > "
                    f"{MIN_CANDIDATE_NORMAL_COSINE} of its length (it points into the wall or "
                    "along it)"
                )
        return self

    def origin_W(self) -> np.ndarray:
        """p_WA (3,) in meters: the wall frame origin in world."""
        return np.array([self.position_m[0], self.position_m[1], 0.0], dtype=float)

    def candidate_normal_W(self, candidate: CandidateConfig) -> np.ndarray:
        """Unit outward normal (3,) of a candidate in world."""
        normal = self.rotation_WA() @ np.asarray(candidate.normal, dtype=float)
        return normal / np.linalg.norm(normal)

    def find_candidate(self, name: str) -> CandidateConfig:
        """The candidate called ``name``; raises ConfigError listing the known names."""
        for candidate in self.candidates:
            if candidate.name == name:
                return candidate
        raise ConfigError(
            f"candidate {name!r} is not on the wall; known: {[c.name for c in self.candidates]}"
        )

    def add_to_plant(self, plant, hand_friction_mu: float) -> None:
        """Body ``name`` (model instance ``name``) welded to world, a box collision
        geometry with the wall's friction, one small visual-only sphere per candidate,
        and a box patch (collision and visual) for every candidate whose normal or
        friction differs from the wall's (:func:`candidate_needs_patch`)."""
        from pydrake.geometry import Box

        wall_mu = (self.friction_mu if self.friction_mu == hand_friction_mu
                   else surface_friction(hand_friction_mu, self.friction_mu))
        body = self._add_body(plant, wall_mu)
        for candidate in self.candidates:
            candidate_markers(plant, body, [(candidate.name, candidate.position_m)])
            if candidate_needs_patch(candidate):
                X_AP, size = candidate_patch_pose(candidate)
                patch = Box(*size)
                surface_mu = candidate.surface_mu or self.friction_mu
                plant.RegisterCollisionGeometry(
                    body, X_AP, patch, f"patch_{candidate.name}",
                    rigid_properties(surface_friction(hand_friction_mu, surface_mu)))
                shade = min(surface_mu, 1.0)
                plant.RegisterVisualGeometry(body, X_AP, patch, f"patch_{candidate.name}_visual",
                                             np.array([0.2, 0.3 + 0.5 * shade, 0.9, 0.8]))


def candidate_needs_patch(candidate: CandidateConfig) -> bool:
    """True when a candidate's surface differs from the wall's own (its normal is rotated
    or it has a ``surface_mu``): it then gets a box patch of its own."""
    normal = np.asarray(candidate.normal, dtype=float)
    normal = normal / np.linalg.norm(normal)
    return bool(np.linalg.norm(normal - np.array([1.0, 0.0, 0.0])) > 1e-9
                or candidate.surface_mu > 0.0)


def candidate_patch_pose(candidate: CandidateConfig):
    """(X_AP, size): the pose in the wall frame A of the candidate's patch box (its
    outer face through the candidate point, its x axis the candidate's normal, its z axis
    the surface frame's up-leaning tangent of
    :func:`~drake_handmpc.core.contacts.rotation_from_normal`) and the box size in meters."""
    from pydrake.math import RigidTransform, RotationMatrix

    R_AS = rotation_from_normal(candidate.normal)  # [b t n]
    n = R_AS[:, 2]
    R_AP = RotationMatrix(np.column_stack([n, R_AS[:, 0], R_AS[:, 1]]))  # [n b t]
    centre = np.asarray(candidate.position_m, dtype=float) - 0.5 * PATCH_SIZE_M[0] * n
    return RigidTransform(R_AP, centre), PATCH_SIZE_M


def place_wall(wall: WallConfig, distance_m: float) -> WallConfig:
    """Moves ``wall`` (in place) along its outward normal n so that its face lies
    ``distance_m`` from the world origin on the side opposite n (``n . p_A = -distance_m``),
    keeping its place along the face; returns it. The normal is rounded to 12 decimals,
    so a wall at a right angle moves exactly (cos(pi/2) is 6e-17, not 0)."""
    distance = require_finite_scalar("distance_m", distance_m)
    normal = np.round(wall.rotation_WA()[:2, 0], 12) + 0.0
    origin = np.asarray(wall.position_m, dtype=float)
    origin = origin - (float(normal @ origin) + distance) * normal
    wall.position_m = [float(v) for v in origin]
    return wall
