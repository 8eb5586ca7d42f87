"""What a surface is: the :class:`Surface` protocol, the registry of surface kinds and the
helpers every kind shares (a yaw rotation, a face's half-planes, contact materials).

A surface kind is a dataclass registered with :func:`register_surface` under the name a
scenario writes in ``kind:``. It places its geometry in the plant and yields what the
planners need: its hand-contact candidates, its footstep half-planes and the CoM
half-planes of the reduced model (the trunk may not touch it). Lengths in meters, angles
in radians, forces in newtons, friction coefficients dimensionless.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_finite_scalar,
    require_nonnegative,
    require_positive,
)

GROUND_HALF_SIZE_M = 20.0
"""Half the side of the square ground slab, in meters (the slab is 40 m x 40 m)."""

FOOT_CLEARANCE_M = 0.35
"""Default distance footstep centres keep from a surface's face, in meters (the paper's,
Sec. V-C): every surface kind, the reduced model's wall and the push sweeps use it."""


@typing.runtime_checkable
class Surface(typing.Protocol):
    """One surface of the environment (a wall, a box, a tilted panel, ...).

    Attributes:
        kind: the registered kind name (a class attribute, the YAML ``kind:``).
        name: unique among the scenario's surfaces; names its plant body.
        friction_mu: Coulomb friction of the surface against the hand, dimensionless.
    """

    kind: typing.ClassVar[str]
    name: str
    friction_mu: float

    def validate(self, prefix: str) -> Surface:
        """Raises ConfigError naming ``prefix``.field and the value; returns self."""

    def add_to_plant(self, plant, hand_friction_mu: float) -> None:
        """Registers the surface's body and geometry in an unfinalized MultibodyPlant.

        ``hand_friction_mu`` is the coefficient the hands carry; a surface whose own
        coefficient differs registers :func:`surface_friction` of the two, so that
        Drake's combination of the pair is the surface's ``friction_mu``."""

    def contact_candidates(self) -> list:
        """Its hand-contact points as :class:`drake_handmpc.core.contacts.ContactCandidate`
        in world (names unique within the scenario)."""

    def no_step_half_planes(self) -> list:
        """Footstep half-planes (:class:`drake_handmpc.walking.plan.NoStepHalfPlane`)."""

    def body_half_planes(self) -> list:
        """CoM half-planes the reduced model treats as the trunk touching the surface."""

    def visual_boxes(self) -> list[SurfaceBox]:
        """Its geometry as world boxes, for drawings and renderings."""

    def face_W(self) -> tuple[np.ndarray, np.ndarray]:
        """(p_WF (3,), n_W (3,)): a point on its robot-facing face, m, and the face's
        unit outward normal (toward the robot)."""


@dataclass(frozen=True)
class SurfaceBox:
    """A box of a surface's geometry in world: ``R_WB`` (3, 3), centre ``p_WB`` (3,) in m,
    full side lengths ``size_m`` (3,) in m, and an RGBA ``color``."""

    name: str
    R_WB: np.ndarray
    p_WB: np.ndarray
    size_m: tuple[float, float, float]
    color: tuple[float, float, float, float] = (0.75, 0.7, 0.6, 0.6)

    def corners_W(self) -> np.ndarray:
        """(8, 3) corner points in world, m."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return (self.R_WB @ (0.5 * signs * np.asarray(self.size_m)).T).T + self.p_WB


def validate_name(prefix: str, name) -> None:
    """A surface or candidate name: a non-empty string without surrounding spaces."""
    if not isinstance(name, str) or not name or name != name.strip():
        raise ConfigError(f"{prefix}.name={name!r} must be a non-empty string without "
                          "surrounding spaces")


class BoxSurface:
    """What the kinds made of one welded box share (the wall, a box, a tilted panel).

    A surface frame A is placed in W by ``origin_W`` and ``rotation_WA`` (by default a
    yaw about world z); the robot-facing face passes through A's origin with outward
    normal x_A; the body is one box (``_box_A``: its centre in A and its size, by
    default standing on A's origin: ``[-depth / 2, 0, height / 2]``) in the colour
    ``color``; candidates are given in A. A subclass is a dataclass with the fields
    ``name``, ``position_m``, ``yaw_rad``, ``size_m`` (depth, width, height, m),
    ``friction_mu``, ``foot_clearance_m``, ``body_clearance_m`` and ``candidates``
    (each with ``name``, ``mu``, ``max_normal_force_n`` and ``validate(prefix)``), and
    supplies ``origin_W`` and ``candidate_normal_W``.
    """

    color: typing.ClassVar[tuple[float, float, float, float]]

    def _validate_body(self, prefix: str, position_size: int):
        """Checks the fields every kind has; returns (position, size) as arrays."""
        validate_name(prefix, self.name)
        position = require_finite_array(f"{prefix}.position_m", self.position_m,
                                        (position_size,))
        require_finite_scalar(f"{prefix}.yaw_rad", self.yaw_rad)
        size = require_finite_array(f"{prefix}.size_m", self.size_m, (3,))
        if np.any(size <= 0.0):
            raise ConfigError(f"{prefix}.size_m={self.size_m!r} must be > 0 in every axis")
        require_positive(f"{prefix}.friction_mu", self.friction_mu)
        require_nonnegative(f"{prefix}.foot_clearance_m", self.foot_clearance_m)
        require_nonnegative(f"{prefix}.body_clearance_m", self.body_clearance_m)
        return position, size

    def _validated_candidates(self, prefix: str):
        """Yields ``(where, candidate)`` for each candidate once its own fields are valid
        and its name is unique (``where``: its field path, for the kind's own checks)."""
        names = set()
        for index, candidate in enumerate(self.candidates):
            where = f"{prefix}.candidates[{index}]"
            candidate.validate(where)
            if candidate.name in names:
                raise ConfigError(f"{where}.name={candidate.name!r} is not unique")
            names.add(candidate.name)
            yield where, candidate

    def rotation_WA(self) -> np.ndarray:
        """R_WA (3, 3) of the surface frame."""
        return yaw_rotation(self.yaw_rad)

    def face_W(self) -> tuple[np.ndarray, np.ndarray]:
        """(p_WA, the outward normal x_A in W): the face's origin and normal."""
        return self.origin_W(), self.rotation_WA()[:, 0]

    def candidate_position_W(self, candidate) -> np.ndarray:
        """p_WC (3,) in meters of a candidate."""
        return self.origin_W() + self.rotation_WA() @ np.asarray(candidate.position_m, float)

    def contact_candidates(self) -> list:
        """The candidates as :class:`drake_handmpc.core.contacts.ContactCandidate` in world."""
        from drake_handmpc.core.contacts import ContactCandidate

        return [ContactCandidate.from_normal(
            self.candidate_position_W(c), self.candidate_normal_W(c), c.mu,
            c.max_normal_force_n, c.name) for c in self.candidates]

    def no_step_half_planes(self, min_distance_m: float | None = None) -> list:
        """Footstep centres keep ``min_distance_m`` (default ``foot_clearance_m``) in front
        of the face: ``n . p >= n . p_A + min_distance_m`` with n the outward normal's
        horizontal part (none for a face that looks straight up)."""
        if min_distance_m is None:
            min_distance_m = self.foot_clearance_m
        return self._face_half_planes(min_distance_m)

    def body_half_planes(self) -> list:
        """The CoM keeps ``body_clearance_m`` in front of the face: the walking MPC's keep-out
        rows on both plants, and the reduced model's body-contact fall."""
        return self._face_half_planes(self.body_clearance_m)

    def _face_half_planes(self, distance_m: float) -> list:
        plane = face_half_plane(*self.face_W(), distance_m)
        return [plane] if plane is not None else []

    def _box_A(self) -> tuple[np.ndarray, tuple[float, float, float]]:
        depth, width, height = (float(v) for v in self.size_m)
        return np.array([-0.5 * depth, 0.0, 0.5 * height]), (depth, width, height)

    def visual_boxes(self) -> list[SurfaceBox]:
        """The body's box in world."""
        centre_A, size = self._box_A()
        R_WA = self.rotation_WA()
        return [SurfaceBox(self.name, R_WA, self.origin_W() + R_WA @ centre_A, size,
                           self.color)]

    def _add_body(self, plant, friction_mu: float):
        """Body ``name`` (model instance ``name``) welded to world at A, its box as
        collision geometry of Coulomb friction ``friction_mu`` and as visual geometry;
        returns the body."""
        from pydrake.geometry import Box
        from pydrake.math import RigidTransform, RotationMatrix

        body = add_welded_body(plant, self.name, RigidTransform(
            RotationMatrix(self.rotation_WA()), self.origin_W()))
        centre_A, size = self._box_A()
        X_AB = RigidTransform(centre_A)
        box = Box(*size)
        plant.RegisterCollisionGeometry(body, X_AB, box, f"{self.name}_collision",
                                        rigid_properties(friction_mu))
        plant.RegisterVisualGeometry(body, X_AB, box, f"{self.name}_visual",
                                     np.array(self.color))
        return body


_KINDS: dict[str, type] = {}


def register_surface(cls):
    """Class decorator: registers a surface dataclass under its ``kind`` class attribute,
    so a scenario can declare ``surfaces: [{kind: <kind>, ...}]``. Raises ConfigError if
    the kind is empty or already taken by another class."""
    kind = getattr(cls, "kind", "")
    if not isinstance(kind, str) or not kind:
        raise ConfigError(f"surface class {cls.__name__} needs a non-empty `kind` string")
    if kind in _KINDS and _KINDS[kind] is not cls:
        raise ConfigError(f"surface kind {kind!r} is already registered by "
                          f"{_KINDS[kind].__name__}")
    _KINDS[kind] = cls
    return cls


def surface_kinds() -> dict[str, type]:
    """Every registered surface kind: name -> dataclass."""
    return dict(_KINDS)


def surface_class(kind, where: str = "surfaces[?].kind") -> type:
    """The dataclass of ``kind``, or ConfigError listing the known kinds."""
    if kind not in _KINDS:
        raise ConfigError(f"{where}={kind!r} is not a surface kind; known: {sorted(_KINDS)}")
    return _KINDS[kind]


def yaw_rotation(yaw_rad: float) -> np.ndarray:
    """R (3, 3) of a rotation by ``yaw_rad`` about world z."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def face_half_plane(point_W, normal_W, distance_m: float):
    """The half-plane of xy points at least ``distance_m`` in front of a face: with n the
    face normal's xy part (unit) and p a point on the face, ``n . q >= n . p + distance``.
    Returns a NoStepHalfPlane, or None for a face without a horizontal normal."""
    from drake_handmpc.walking.plan import NoStepHalfPlane

    normal = np.asarray(normal_W, dtype=float)[:2]
    length = float(np.linalg.norm(normal))
    if length < 1e-9:
        return None
    if abs(length - 1.0) > 1e-12:  # a unit normal is used as given, bit for bit
        normal = normal / length
    offset = float(normal @ np.asarray(point_W, dtype=float)[:2]) + distance_m
    return NoStepHalfPlane(normal_xy=(float(normal[0]), float(normal[1])), offset_m=offset)


def surface_friction(hand_mu: float, contact_mu: float) -> float:
    """The Coulomb coefficient to give a surface so that Drake's combination with the
    hand's, 2 a b / (a + b), is ``contact_mu`` (the hand carries ``hand_mu``).

    Raises ConfigError unless 0 < contact_mu < 2 hand_mu (the combination's range)."""
    if not 0.0 < contact_mu < 2.0 * hand_mu:
        raise ConfigError(f"candidate mu={contact_mu!r} must lie in (0, 2 x the hand's "
                          f"friction_mu={2.0 * hand_mu!r}) to be realizable against the hand")
    return contact_mu * hand_mu / (2.0 * hand_mu - contact_mu)


def rigid_properties(friction_mu: float, resolution_hint_m: float | None = None):
    """Proximity properties of the environment: friction, and rigid hydroelastic (which
    only matters under the hydroelastic contact model; point contact ignores it). Curved
    shapes (a cylinder, a sphere) need a mesh ``resolution_hint_m`` in m; boxes do not."""
    from pydrake.geometry import (
        AddContactMaterial,
        AddRigidHydroelasticProperties,
        ProximityProperties,
    )
    from pydrake.multibody.plant import CoulombFriction

    properties = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(friction_mu, friction_mu),
                       properties=properties)
    if resolution_hint_m is None:
        AddRigidHydroelasticProperties(properties)
    else:
        AddRigidHydroelasticProperties(resolution_hint_m, properties)
    return properties


def add_ground(plant, friction_mu: float) -> None:
    """Registers the ground with ``plant``'s world body: a square slab
    ``2 GROUND_HALF_SIZE_M`` (40 m) wide, 1 m thick,
    with its top at z = 0 and Coulomb friction ``friction_mu`` (dimensionless). A slab,
    not a HalfSpace: the HalfSpace makes SAP warn about deformable contact on every build."""
    from pydrake.geometry import Box
    from pydrake.math import RigidTransform

    X_WG = RigidTransform([0.0, 0.0, -0.5])
    slab = Box(2 * GROUND_HALF_SIZE_M, 2 * GROUND_HALF_SIZE_M, 1.0)
    plant.RegisterCollisionGeometry(
        plant.world_body(), X_WG, slab, "ground", rigid_properties(friction_mu)
    )
    plant.RegisterVisualGeometry(
        plant.world_body(), X_WG, slab, "ground_visual", np.array([0.5, 0.5, 0.45, 1.0])
    )


def add_welded_body(plant, name: str, X_WA):
    """A massless body ``name`` (in its own model instance ``name``) welded to world at
    ``X_WA``; returns the body. Massless: a welded body's mass still enters the plant's
    CoM and total mass, which the controller and the CoM estimator read."""
    from pydrake.multibody.tree import SpatialInertia

    instance = plant.AddModelInstance(name)
    body = plant.AddRigidBody(name, instance, SpatialInertia.Zero())
    plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WA)
    return body


def candidate_markers(plant, body, candidates_A) -> None:
    """A small visual-only sphere at every ``(name, p_A)`` of ``candidates_A`` on body."""
    from pydrake.geometry import Sphere
    from pydrake.math import RigidTransform

    for name, p_A in candidates_A:
        plant.RegisterVisualGeometry(
            body, RigidTransform(np.asarray(p_A, dtype=float)), Sphere(0.02),
            f"candidate_{name}", np.array([0.1, 0.7, 0.2, 1.0]),
        )
