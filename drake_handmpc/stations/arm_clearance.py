"""How close the humanoid's arms come to the environment's surfaces, from logged positions.

The model's arm links have visual geometry only (``humanoid.py``: only the hands, feet,
legs, pelvis, torso and head collide), so in the simulation an upper arm or forearm can
pass through a wall without any force. A recovery that needs the arm inside a wall is one
a real robot cannot make; :mod:`drake_handmpc.running.push_limits` does not count it as
recovered within limits.

The clearance is computed after the run from the logged generalized positions: each
upper arm and forearm is the capsule of its visual cylinder's radius around its
joint-to-joint segment (``ARM_LINKS``), and each surface is the boxes it reports
(``Surface.visual_boxes``, the walls', boxes' and panels' collision boxes). A negative
gap is how deep the capsule's surface lies inside a box. It is judged at the log's
samples (every ``simulation.log_period_s``, 10 ms by default). Lengths in meters.
"""

from __future__ import annotations

import numpy as np

from drake_handmpc.core.errors import ConfigError

ARM_LINKS = (
    # (body, segment end in the body frame from its origin, capsule radius), in meters:
    # the joint-to-joint segment and the radius of the link's visual cylinder.
    ("left_upper_arm", (0.0, 0.0, -0.26), 0.04),
    ("left_forearm", (0.0, 0.0, -0.24), 0.035),
    ("right_upper_arm", (0.0, 0.0, -0.26), 0.04),
    ("right_forearm", (0.0, 0.0, -0.24), 0.035),
)
"""The arm links judged, with their segments and radii (must match the model)."""

POINTS_PER_LINK = 9
"""Points sampled evenly along each segment, ends included: the distance to a box face
is linear along a segment, so its ends are exact there; the inner points catch edges."""


def _box_coordinates(points_W, box):
    """(K, 3) points in the box's frame from its centre, and their excess over the half
    sizes (positive along an axis where the point is beyond the box's faces)."""
    points = np.atleast_2d(np.asarray(points_W, dtype=float))
    local = (points - np.asarray(box.p_WB, dtype=float)) @ np.asarray(box.R_WB, dtype=float)
    return local, np.abs(local) - 0.5 * np.asarray(box.size_m, dtype=float)


def _signed_distance(excess) -> np.ndarray:
    outside = np.linalg.norm(np.maximum(excess, 0.0), axis=1)
    inside = np.minimum(np.max(excess, axis=1), 0.0)
    return outside + inside


def box_signed_distance(points_W, box) -> np.ndarray:
    """Signed distance (m) from points to an oriented box: positive outside (Euclidean
    distance to the box), negative inside (minus the distance to the nearest face).

    Args:
        points_W: (K, 3) points in world, m.
        box: a :class:`~drake_handmpc.environment.surface.SurfaceBox`.
    Returns:
        (K,) distances, m.
    """
    return _signed_distance(_box_coordinates(points_W, box)[1])


def box_distance_and_gradient(points_W, box) -> tuple[np.ndarray, np.ndarray]:
    """:func:`box_signed_distance` and its gradient, (K,) and (K, 3): the unit vectors in
    world from the box's nearest point to each point outside it, and the normal of the
    nearest face for a point inside (where two faces are equally near, the first axis's).
    """
    local, excess = _box_coordinates(points_W, box)
    beyond = np.maximum(excess, 0.0)
    outside = np.linalg.norm(beyond, axis=1)
    rows = np.arange(local.shape[0])
    axis = np.argmax(excess, axis=1)
    gradient = np.zeros_like(local)
    gradient[rows, axis] = np.where(local[rows, axis] >= 0.0, 1.0, -1.0)  # inside
    is_outside = outside > 0.0
    if is_outside.any():  # from the nearest point: the signed excess, normalised
        offset = np.copysign(beyond, local) / np.where(is_outside, outside, 1.0)[:, None]
        gradient = np.where(is_outside[:, None], offset, gradient)
    distance = outside + np.minimum(np.max(excess, axis=1), 0.0)
    return distance, gradient @ np.asarray(box.R_WB, dtype=float).T


# Each link's sample points in its body frame (L, POINTS_PER_LINK, 3), m, and their radii.
_POINTS_B = np.array([np.linspace(0.0, 1.0, POINTS_PER_LINK)[:, None] * np.asarray(end_B)
                      for _, end_B, _ in ARM_LINKS])
_RADII = np.repeat([radius for _, _, radius in ARM_LINKS], POINTS_PER_LINK)


def arm_link_points_W(plant, context) -> np.ndarray:
    """The sample points of every arm link in world at the context's positions, m:
    (L, POINTS_PER_LINK, 3) in ``ARM_LINKS`` order (``plant``: the humanoid's)."""
    points = np.empty_like(_POINTS_B)
    for k, (name, _, _) in enumerate(ARM_LINKS):
        X_WB = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(name))
        points[k] = X_WB.multiply(_POINTS_B[k].T).T
    return points


def arm_surface_gaps(q, boxes) -> np.ndarray:
    """Per sample, the smallest gap between an arm link and a surface box, m.

    Args:
        q: (T, nq) a humanoid station's logged generalized positions (``log.q``: the
            humanoid's, :func:`drake_handmpc.stations.humanoid.kinematics_plant`).
        boxes: the surfaces' :class:`~drake_handmpc.environment.surface.SurfaceBox` list.
    Returns:
        (T,) gaps (negative: a link inside a box by that much); +inf without a box.
    Raises:
        ConfigError: ``q`` does not hold the humanoid's positions.
    """
    from drake_handmpc.stations.humanoid import kinematics_plant

    plant, context, _ = kinematics_plant()
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.ndim != 2 or q.shape[1] != plant.num_positions():
        raise ConfigError(f"q of shape {q.shape} does not hold the humanoid's "
                          f"{plant.num_positions()} positions")
    gaps = np.full(q.shape[0], np.inf)
    if not boxes:
        return gaps
    for t in range(q.shape[0]):
        plant.SetPositions(context, q[t])
        flat = arm_link_points_W(plant, context).reshape(-1, 3)
        gaps[t] = min(float(np.min(box_signed_distance(flat, box) - _RADII)) for box in boxes)
    return gaps
