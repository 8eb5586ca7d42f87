"""Hand-contact candidates: a point on a surface, its frame, friction and force limit.

A candidate's surface frame S has ``R_WS = [b t n]``: ``b`` and ``t`` span the
tangent plane and ``n`` is the unit normal pointing out of the surface toward
the robot. ``f`` is the force the surface applies ON the robot at
the contact point; in S its components ``(f_b, f_t, f_n) = R_WS^T f_W`` must
lie in the linearized friction cone (paper, eq. friction_cone)::

    |f_b| <= mu f_n,   |f_t| <= mu f_n,   0 <= f_n <= f_n_max.

This module also holds the reachability helpers of Algorithm 1: which
candidates lie within an arm's length of the shoulder and how many MPC steps
``N_D`` the hand needs to get there. Lengths in metres, forces in newtons,
times in seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import (
    require_finite_array,
    require_nonnegative,
    require_positive,
)

ROTATION_TOLERANCE = 1e-6
"""Max entry of |R^T R - I| and |det R - 1| accepted for a rotation matrix.

Loose enough for rotations typed with 7 significant digits or built from a
normal in float64, tight enough that the friction pyramid stays a pyramid.
"""

# Rows of the friction pyramid in the surface frame: PYRAMID_ROWS(mu) @ f_S <= rhs.
_PYRAMID_SIGNS = np.array(
    [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
)  # +-f_b, +-f_t rows


def friction_pyramid(mu: float, max_normal_force: float) -> tuple[np.ndarray, np.ndarray]:
    """The linearized friction cone as ``A f_S <= b`` in the surface frame.

    Args:
        mu: friction coefficient (dimensionless, > 0).
        max_normal_force: f_n_max in N (> 0).
    Returns:
        (A, b): a (6, 3) matrix and (6,) vector in N. Rows: f_b <= mu f_n,
        -f_b <= mu f_n, f_t <= mu f_n, -f_t <= mu f_n, f_n <= f_n_max, -f_n <= 0.
    """
    mu = require_positive("mu", mu)
    f_max = require_positive("max_normal_force", max_normal_force)
    A = np.zeros((6, 3))
    A[:4, :2] = _PYRAMID_SIGNS
    A[:4, 2] = -mu
    A[4, 2] = 1.0
    A[5, 2] = -1.0
    b = np.array([0.0, 0.0, 0.0, 0.0, f_max, 0.0])
    return A, b


def _require_rotation(name: str, value) -> np.ndarray:
    if hasattr(value, "matrix") and callable(value.matrix):
        value = value.matrix()  # a pydrake RotationMatrix
    R = require_finite_array(name, value, (3, 3))
    orthogonality_error = float(np.max(np.abs(R.T @ R - np.eye(3))))
    determinant = float(np.linalg.det(R))
    if orthogonality_error > ROTATION_TOLERANCE or abs(determinant - 1.0) > ROTATION_TOLERANCE:
        raise ConfigError(
            f"{name}={R.tolist()!r} must be a rotation matrix (R^T R = I and det R = +1 "
            f"within {ROTATION_TOLERANCE}); got max|R^T R - I|={orthogonality_error:.3g}, "
            f"det={determinant:.6g}"
        )
    return R


def rotation_from_normal(normal, tangent_hint=(0.0, 0.0, 1.0)) -> np.ndarray:
    """A surface frame ``R_WS = [b t n]`` whose third column is ``normal`` normalized.

    Args:
        normal: (3,) outward surface normal (any positive length, unitless).
        tangent_hint: (3,) direction ``t`` should lean toward (projected onto the
            tangent plane); the world z axis by default, so on a wall ``t``
            points up. Replaced by world x when nearly parallel to the normal.
    Returns:
        (3, 3) rotation matrix.
    """
    n = require_finite_array("normal", normal, (3,))
    length = float(np.linalg.norm(n))
    if not length > 1e-9:
        raise ConfigError(f"normal={n.tolist()!r} must be a non-zero vector")
    n = n / length
    hint = require_finite_array("tangent_hint", tangent_hint, (3,))
    t = hint - (hint @ n) * n
    if np.linalg.norm(t) < 1e-6:
        hint = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t = hint - (hint @ n) * n
    t = t / np.linalg.norm(t)
    b = np.cross(t, n)
    return np.column_stack([b, t, n])


class ContactCandidate:
    """One point the hand may push on: position, surface frame, friction, force limit.

    Args:
        position: p_W (3,) of the contact point in the world frame, in m; its
            height p_z must be > 0 (eq. 8 divides by it).
        rotation: R_WS, a (3, 3) array or a pydrake ``RotationMatrix``; columns b, t,
            n with n the unit normal out of the surface toward the robot. Must be a
            proper rotation within :data:`ROTATION_TOLERANCE`.
        mu: friction coefficient of the linearized cone, finite and > 0.
        max_normal_force: f_n_max in N, finite and > 0.
        name: a label for printouts and plans, a string. ``""`` (the default) leaves the
            candidate unnamed, which the math functions accept; where names identify the
            chosen contact (the planner system, scenarios) an empty name is refused.
            Anything but a string (``None``) is refused.

    Raises ConfigError naming the field for every invalid value. Instances are
    immutable (arrays are read-only copies).
    """

    __slots__ = ("_position", "_rotation", "_mu", "_max_normal_force", "_name")

    def __init__(self, position, rotation, mu, max_normal_force, name: str = ""):
        p = require_finite_array("position", position, (3,))
        if not p[2] > 0.0:
            raise ConfigError(f"position p_z={p[2]!r} must be > 0 m (above the ground)")
        R = _require_rotation("rotation", rotation)
        p = p.copy()
        R = R.copy()
        p.setflags(write=False)
        R.setflags(write=False)
        object.__setattr__(self, "_position", p)
        object.__setattr__(self, "_rotation", R)
        object.__setattr__(self, "_mu", require_positive("mu", mu))
        object.__setattr__(
            self, "_max_normal_force", require_positive("max_normal_force", max_normal_force)
        )
        if not isinstance(name, str):
            raise ConfigError(f"name={name!r} must be a string ('' leaves the candidate "
                              "unnamed)")
        object.__setattr__(self, "_name", name)

    def __setattr__(self, key, value):
        raise AttributeError("ContactCandidate is immutable")

    def __reduce__(self):
        """Pickles (and copies) through the constructor, which re-validates; the generic
        slot-by-slot path would hit the refused attribute writes."""
        return (type(self), (self._position.copy(), self._rotation.copy(), self._mu,
                             self._max_normal_force, self._name))

    def __copy__(self) -> ContactCandidate:
        return self  # immutable: a shallow copy may share everything

    def __deepcopy__(self, memo) -> ContactCandidate:
        """An independent candidate: its own read-only copies of the arrays, the same
        values, not validated again (the values are already valid)."""
        copy = object.__new__(type(self))
        for key in ("_position", "_rotation"):
            array = getattr(self, key).copy()
            array.setflags(write=False)
            object.__setattr__(copy, key, array)
        for key in ("_mu", "_max_normal_force", "_name"):
            object.__setattr__(copy, key, getattr(self, key))
        memo[id(self)] = copy
        return copy

    @classmethod
    def from_normal(
        cls, position, normal, mu, max_normal_force, name: str = "", tangent_hint=(0.0, 0.0, 1.0)
    ) -> ContactCandidate:
        """A candidate from its outward normal (length > 0); see :func:`rotation_from_normal`."""
        return cls(position, rotation_from_normal(normal, tangent_hint), mu, max_normal_force, name)

    @classmethod
    def from_pose(cls, X_WS, mu, max_normal_force, name: str = "") -> ContactCandidate:
        """A candidate from its surface pose X_WS, a pydrake ``RigidTransform`` (the
        translation is the contact point, the rotation ``[b t n]``)."""
        if not (hasattr(X_WS, "rotation") and hasattr(X_WS, "translation")):
            raise ConfigError(f"X_WS={X_WS!r} must be a pydrake RigidTransform")
        return cls(X_WS.translation(), X_WS.rotation(), mu, max_normal_force, name)

    @property
    def pose(self):
        """X_WS as a pydrake ``RigidTransform`` (the surface frame at the contact point)."""
        from pydrake.math import RigidTransform, RotationMatrix

        return RigidTransform(RotationMatrix(self._rotation), self._position)

    @property
    def position(self) -> np.ndarray:
        """p_W (3,) in m."""
        return self._position

    @property
    def rotation(self) -> np.ndarray:
        """R_WS (3, 3)."""
        return self._rotation

    @property
    def normal(self) -> np.ndarray:
        """Unit outward normal n (3,) in the world frame."""
        return self._rotation[:, 2]

    @property
    def mu(self) -> float:
        return self._mu

    @property
    def max_normal_force(self) -> float:
        """f_n_max in N."""
        return self._max_normal_force

    @property
    def name(self) -> str:
        return self._name

    def __repr__(self) -> str:
        return (
            f"ContactCandidate(name={self._name!r}, position={self._position.tolist()}, "
            f"normal={np.round(self.normal, 6).tolist()}, mu={self._mu}, "
            f"max_normal_force={self._max_normal_force})"
        )

    def friction_pyramid(self) -> tuple[np.ndarray, np.ndarray]:
        """``A f_S <= b`` in the surface frame; see :func:`friction_pyramid`."""
        return friction_pyramid(self._mu, self._max_normal_force)

    def friction_pyramid_world(self) -> tuple[np.ndarray, np.ndarray]:
        """``A_W f_W <= b`` on the world-frame force (A_W = A R_WS^T), b in N."""
        A, b = self.friction_pyramid()
        return A @ self._rotation.T, b

    def to_surface(self, force_W) -> np.ndarray:
        """(..., 3) world force in N -> (f_b, f_t, f_n) in N."""
        return np.asarray(force_W, dtype=float) @ self._rotation

    def cone_violation(self, force_W) -> np.ndarray:
        """(...) largest pyramid-row violation in N of (..., 3) world forces (<= 0 inside)."""
        A, b = self.friction_pyramid()
        return np.max(self.to_surface(force_W) @ A.T - b, axis=-1)

    def vertical_force_range(self) -> tuple[float, float]:
        """(lo, hi) in N of the world-z component f_z over the friction pyramid.

        ``f_z = f_n (R_zb s_b mu + R_zt s_t mu + R_zn)`` with s_b, s_t in [-1, 1]
        and 0 <= f_n <= f_n_max, so the extremes sit at f_n = f_n_max or 0.
        """
        r = self._rotation[2]
        spread = self._mu * (abs(r[0]) + abs(r[1]))
        lo = self._max_normal_force * min(0.0, r[2] - spread)
        hi = self._max_normal_force * max(0.0, r[2] + spread)
        return lo, hi


def pyramid_rows_world(rotations, mu, max_normal_force):
    """Friction pyramids as world-frame rows ``P f_W <= rhs``: P (N, 6, 3), rhs (N, 6) in N.

    Row order as :func:`drake_handmpc.core.contacts.friction_pyramid`: with b, t, n
    the columns of R_WS, the rows are +-b - mu n, +-t - mu n, n, -n.
    """
    b, t, n = rotations[..., 0], rotations[..., 1], rotations[..., 2]
    mu_n = mu[:, None] * n
    rows = np.stack([b - mu_n, -b - mu_n, t - mu_n, -t - mu_n, n, -n], axis=1)
    rhs = np.zeros((rotations.shape[0], 6))
    rhs[:, 4] = max_normal_force
    return rows, rhs


@dataclass(frozen=True)
class CandidateArrays:
    """A list of candidates stacked into arrays, built once and reused every tick.

    ``positions`` (N, 3) m, ``rotations`` (N, 3, 3), ``mu`` (N,),
    ``max_normal_force`` (N,) N, ``names`` tuple of N strings, and the
    derived ``normals`` (N, 3), ``pyramid_rows`` (N, 6, 3) and ``pyramid_rhs``
    (N, 6) N of :func:`pyramid_rows_world`, precomputed for the planner.
    """

    positions: np.ndarray
    rotations: np.ndarray
    mu: np.ndarray
    max_normal_force: np.ndarray
    names: tuple[str, ...]
    normals: np.ndarray
    pyramid_rows: np.ndarray
    pyramid_rhs: np.ndarray

    def __len__(self) -> int:
        return len(self.names)


def stack_candidates(candidates: Sequence[ContactCandidate] | CandidateArrays) -> CandidateArrays:
    """Stacks validated candidates into :class:`CandidateArrays` (a no-op if already stacked)."""
    if isinstance(candidates, CandidateArrays):
        return candidates
    candidates = list(validated_candidates(candidates))
    count = len(candidates)
    if count == 0:
        return CandidateArrays(
            np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0), (),
            np.zeros((0, 3)), np.zeros((0, 6, 3)), np.zeros((0, 6)),
        )
    rotations = np.array([c.rotation for c in candidates])
    mu = np.array([c.mu for c in candidates])
    max_normal_force = np.array([c.max_normal_force for c in candidates])
    rows, rhs = pyramid_rows_world(rotations, mu, max_normal_force)
    arrays = CandidateArrays(
        positions=np.array([c.position for c in candidates]),
        rotations=rotations,
        mu=mu,
        max_normal_force=max_normal_force,
        names=tuple(c.name for c in candidates),
        normals=np.ascontiguousarray(rotations[:, :, 2]),
        pyramid_rows=rows,
        pyramid_rhs=rhs,
    )
    for name in ("positions", "rotations", "mu", "max_normal_force", "normals",
                 "pyramid_rows", "pyramid_rhs"):
        getattr(arrays, name).setflags(write=False)
    return arrays


def validated_candidates(candidates, require_names: bool = False
                         ) -> tuple[ContactCandidate, ...]:
    """``candidates`` as a tuple, or ConfigError naming the first entry that is not a
    :class:`ContactCandidate`, whose name is already taken, or (``require_names``, where
    the names identify the chosen contact in plans, logs and summaries) is empty. An
    empty sequence is allowed: no contact to choose."""
    if isinstance(candidates, ContactCandidate):
        raise ConfigError(f"candidates={candidates!r} must be a list of ContactCandidate, "
                          "not one candidate (write [candidate])")
    if candidates is None or isinstance(candidates, (str, bytes, dict)) or not hasattr(
            candidates, "__iter__"):
        raise ConfigError(f"candidates={candidates!r} must be a list of ContactCandidate")
    candidates = tuple(candidates)
    seen: dict[str, int] = {}
    for index, candidate in enumerate(candidates):
        if not isinstance(candidate, ContactCandidate):
            raise ConfigError(f"candidates[{index}]={candidate!r} must be a ContactCandidate")
        if candidate.name != candidate.name.strip() or (
                require_names and not candidate.name):
            raise ConfigError(f"candidates[{index}].name={candidate.name!r} must be a "
                              "non-empty name without surrounding spaces")
        if candidate.name and candidate.name in seen:
            raise ConfigError(f"candidates[{index}].name={candidate.name!r} is already the "
                              f"name of candidates[{seen[candidate.name]}]; names must be unique")
        seen[candidate.name] = index
    return candidates


def reachable_mask(candidates, shoulder_position, arm_length: float) -> np.ndarray:
    """(N,) bool: which candidates lie within ``arm_length`` m of the shoulder point.

    Args:
        candidates: a sequence of ContactCandidate or CandidateArrays.
        shoulder_position: (3,) shoulder point in the world frame, in m.
        arm_length: reach in m (> 0).
    """
    arrays = stack_candidates(candidates)
    shoulder = require_finite_array("shoulder_position", shoulder_position, (3,))
    reach = require_positive("arm_length", arm_length)
    distance = np.linalg.norm(arrays.positions - shoulder, axis=-1)
    return distance <= reach


def time_to_reach(candidates, hand_position, hand_speed: float, reach_delay: float) -> np.ndarray:
    """(N,) seconds the hand needs to reach each candidate: distance / speed + delay.

    Args:
        hand_position: (3,) current hand point in the world frame, in m.
        hand_speed: average hand speed in m/s (> 0).
        reach_delay: fixed overhead in s (>= 0): deciding, accelerating, settling.
    """
    arrays = stack_candidates(candidates)
    hand = require_finite_array("hand_position", hand_position, (3,))
    speed = require_positive("hand_speed", hand_speed)
    delay = require_nonnegative("reach_delay", reach_delay)
    return np.linalg.norm(arrays.positions - hand, axis=-1) / speed + delay


def reach_steps(times_s, period: float) -> np.ndarray:
    """(N,) int N_D: MPC steps of ``period`` s that elapse before contact, ceil(time / period).

    A candidate reached in exactly k periods can push from step k on, so the
    first N_D = k steps of the slack must stay zero.
    """
    T = require_positive("period", period)
    times = require_finite_array("times_s", times_s)
    if np.any(times < 0.0):
        raise ConfigError(f"times_s={times.tolist()!r} must be >= 0 s")
    # The 1e-9 guards against 0.3 / 0.1 = 2.9999999999999996 rounding up to 4.
    return np.ceil(times / T - 1e-9).astype(int).clip(min=0)


def wall_candidates(
    wall_x: float,
    heights: Sequence[float],
    lateral: Sequence[float],
    mu: float,
    max_normal_force: float,
) -> list[ContactCandidate]:
    """A grid of candidates on a wall ``x = wall_x`` facing -x (toward a robot at x < wall_x).

    Args:
        wall_x: wall plane position in m. heights: z values in m (> 0).
        lateral: y values in m. mu: friction coefficient. max_normal_force: in N.
    """
    x = require_finite_array("wall_x", wall_x)
    rotation = rotation_from_normal((-1.0, 0.0, 0.0))
    return [
        ContactCandidate(
            (float(x), y, z), rotation, mu, max_normal_force, f"wall_y{y:+.2f}_z{z:.2f}"
        )
        for z in heights
        for y in lateral
    ]
