"""The humanoid model: where its SDF lives, how to add it, and its nominal stance.

The model (``models/humanoid.sdf``, written by ``models/make_humanoid.py``) is a
62.5 kg humanoid with a floating ``pelvis`` and 31 actuated revolute joints. Its
names are pinned (the whole-body controller relies on them): bodies ``pelvis``,
``torso``, ``head``, ``{left,right}_foot``, ``{left,right}_hand``; frames
``{left,right}_sole`` (sole centre, z up, x forward), ``{left,right}_palm`` (hand
sphere centre), ``{left,right}_shoulder`` (shoulder joint centre).

Ground contact uses four small collision spheres per foot, whose lowest points are the
sole corners (``SOLE_CORNERS_IN_FOOT``); each hand has one collision sphere. Pelvis,
thighs, shins, torso and head carry collision geometry only so that a fall is seen in
the contact results (see ``falls.py``); collisions between the robot's own geometries
are filtered out by ``add_humanoid``.
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drake_handmpc.core.errors import ConfigError


def _models_directory() -> Path:
    """Where the SDF files are: the installed ``drake_handmpc.models`` package, or, when the
    package is imported from a source checkout without installing it, ``models/`` beside it."""
    try:
        return Path(str(resources.files("drake_handmpc.models")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "models"


HUMANOID_SDF = str(_models_directory() / "humanoid.sdf")
"""Absolute path of the humanoid's SDF file."""

MODEL_INSTANCE_NAME = "humanoid"
BASE_BODY_NAME = "pelvis"
TOTAL_MASS_KG = 62.5
NOMINAL_COM_HEIGHT_M = 0.78  # in meters, the paper's CoM height.

# Feet (must match models/make_humanoid.py), in meters.
FOOT_LENGTH_M = 0.22
FOOT_WIDTH_M = 0.12
ANKLE_HEIGHT_M = 0.07  # ankle axes above the sole.
SOLE_IN_FOOT = np.array([0.03, 0.0, -ANKLE_HEIGHT_M])
"""Position of the sole frame's origin in the foot body frame, in meters."""
SOLE_CORNERS_IN_SOLE = np.array(
    [
        [+FOOT_LENGTH_M / 2, +FOOT_WIDTH_M / 2, 0.0],
        [+FOOT_LENGTH_M / 2, -FOOT_WIDTH_M / 2, 0.0],
        [-FOOT_LENGTH_M / 2, -FOOT_WIDTH_M / 2, 0.0],
        [-FOOT_LENGTH_M / 2, +FOOT_WIDTH_M / 2, 0.0],
    ]
)
"""The four sole-corner contact points (rows, ordered as ``*_foot_corner_{0..3}``) in
the sole frame, in meters."""
SOLE_CORNERS_IN_FOOT = SOLE_CORNERS_IN_SOLE + SOLE_IN_FOOT
"""The same four points in the foot body frame, in meters."""
CORNER_RADIUS_M = 0.005
HAND_RADIUS_M = 0.04
# Lateral distance between the sole centres, in meters (= GaitConfig.nominal_step_width_m).
NOMINAL_FOOT_SEPARATION_M = 0.20

SIDES = ("left", "right")
LEG_JOINT_SUFFIXES = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
ARM_JOINT_SUFFIXES = (
    "shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow",
    "wrist_yaw", "wrist_pitch", "wrist_roll",
)
LEFT_LEG_JOINTS = tuple(f"left_{s}" for s in LEG_JOINT_SUFFIXES)
RIGHT_LEG_JOINTS = tuple(f"right_{s}" for s in LEG_JOINT_SUFFIXES)
LEG_JOINTS = LEFT_LEG_JOINTS + RIGHT_LEG_JOINTS
WAIST_JOINTS = ("waist_yaw", "waist_pitch", "waist_roll")
NECK_JOINTS = ("neck_yaw", "neck_pitch")
LEFT_ARM_JOINTS = tuple(f"left_{s}" for s in ARM_JOINT_SUFFIXES)
RIGHT_ARM_JOINTS = tuple(f"right_{s}" for s in ARM_JOINT_SUFFIXES)
ARM_JOINTS = LEFT_ARM_JOINTS + RIGHT_ARM_JOINTS
ALL_JOINTS = LEG_JOINTS + WAIST_JOINTS + NECK_JOINTS + ARM_JOINTS
"""The 31 actuated joints. Actuator order is not this order: use
``plant.MakeActuationMatrix()`` to map."""

FOOT_BODIES = ("left_foot", "right_foot")
HAND_BODIES = ("left_hand", "right_hand")

# Nominal stance, in radians: knees bent, arms slightly out, elbows bent forward.
_NOMINAL_HIP_PITCH = -0.42
_NOMINAL_KNEE = 0.84
NOMINAL_JOINT_ANGLES: dict[str, float] = {
    "left_hip_pitch": _NOMINAL_HIP_PITCH,
    "right_hip_pitch": _NOMINAL_HIP_PITCH,
    "left_knee": _NOMINAL_KNEE,
    "right_knee": _NOMINAL_KNEE,
    # Foot flat: the ankle undoes hip pitch plus knee.
    "left_ankle_pitch": -(_NOMINAL_HIP_PITCH + _NOMINAL_KNEE),
    "right_ankle_pitch": -(_NOMINAL_HIP_PITCH + _NOMINAL_KNEE),
    "left_shoulder_roll": 0.15,
    "right_shoulder_roll": -0.15,
    "left_elbow": -0.5,
    "right_elbow": -0.5,
}


def add_humanoid(plant: MultibodyPlant, scene_graph=None) -> ModelInstanceIndex:
    """Parses the humanoid into ``plant`` (not yet finalized) and returns its instance.

    If ``scene_graph`` (the SceneGraph the plant is registered with) is given, every
    collision between two of the robot's own geometries is filtered out; without it the
    filter is applied later by ``filter_self_collisions``.
    """
    if plant.is_finalized():
        raise ConfigError("add_humanoid: plant is already finalized")
    (instance,) = Parser(plant).AddModels(HUMANOID_SDF)
    if scene_graph is not None:
        filter_self_collisions(plant, scene_graph, instance)
    return instance


@functools.lru_cache(maxsize=1)
def kinematics_plant():
    """The humanoid alone in a finalized continuous MultibodyPlant, with no scene: for
    forward kinematics at a log's positions (a humanoid station's ``log.q`` is this plant's
    ``q``: its surfaces are welded and add none). Built once per process and shared; its
    context is scratch space, set before every use.

    Returns:
        ``(plant, context, instance)``.
    """
    plant = MultibodyPlant(0.0)
    instance = add_humanoid(plant)
    plant.Finalize()
    return plant, plant.CreateDefaultContext(), instance


def filter_self_collisions(plant: MultibodyPlant, scene_graph, instance) -> None:
    """Excludes all collision pairs within the humanoid (the model has no self-contact)."""
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(instance)]
    geometries = plant.CollectRegisteredGeometries(bodies)
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(geometries)
    )


def nominal_positions(
    plant: MultibodyPlant, instance: ModelInstanceIndex | None = None, *, x_W: float = 0.0,
    y_W: float = 0.0, yaw: float = 0.0,
) -> np.ndarray:
    """The plant's generalized positions with the humanoid in its nominal stance.

    Feet flat on the ground (soles at z = 0), knees bent, pelvis upright, the midpoint of
    the two sole centres at (``x_W``, ``y_W``) in meters and the robot's heading ``yaw``
    in radians. Other models keep their default positions.

    Returns:
        q0, of size ``plant.num_positions()``.
    """
    if instance is None:
        instance = plant.GetModelInstanceByName(MODEL_INSTANCE_NAME)
    for name, value in (("x_W", x_W), ("y_W", y_W), ("yaw", yaw)):
        if not np.isfinite(value):
            raise ConfigError(f"nominal_positions: {name}={value!r} must be finite")
    context = plant.CreateDefaultContext()
    for name, angle in NOMINAL_JOINT_ANGLES.items():
        plant.GetJointByName(name, instance).set_angle(context, angle)
    pelvis = plant.GetBodyByName(BASE_BODY_NAME, instance)
    plant.SetFreeBodyPose(context, pelvis, RigidTransform())
    left = plant.GetFrameByName("left_sole", instance)
    right = plant.GetFrameByName("right_sole", instance)
    p_mid = 0.5 * (
        left.CalcPoseInWorld(context).translation() + right.CalcPoseInWorld(context).translation()
    )
    # Rotate about the sole midpoint, then put it at (x_W, y_W, 0).
    from pydrake.math import RotationMatrix

    R_WP = RotationMatrix.MakeZRotation(yaw)
    p_WP = np.array([x_W, y_W, 0.0]) - R_WP.multiply(p_mid)
    plant.SetFreeBodyPose(context, pelvis, RigidTransform(R_WP, p_WP))
    return plant.GetPositions(context).copy()


def lipm_model(plant: MultibodyPlant, scene_graph, instance: ModelInstanceIndex, q0):
    """The humanoid as the LIPM sees it, read from the plant: a RobotConfig whose mass is
    the instance's total mass (kg), whose CoM height is the CoM's height at ``q0`` (m),
    and whose feet span the sole-corner contact spheres of the left foot (m, in its sole
    frame, lowest points)."""
    from drake_handmpc.core.config import RobotConfig

    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    inspector = scene_graph.model_inspector()
    foot = plant.GetBodyByName("left_foot", instance)
    X_SF = plant.GetFrameByName("left_sole", instance).CalcPose(context, foot.body_frame())
    lowest = []
    for geometry_id in plant.GetCollisionGeometriesForBody(foot):
        shape = inspector.GetShape(geometry_id)
        if type(shape).__name__ != "Sphere":
            continue
        p_FG = inspector.GetPoseInFrame(geometry_id).translation()
        lowest.append(X_SF.multiply(p_FG) - np.array([0.0, 0.0, shape.radius()]))
    if len(lowest) < 3:
        raise ConfigError(f"lipm_model: the left foot has {len(lowest)} contact spheres; "
                          "the sole needs at least 3")
    corners = np.array(lowest)
    span = corners.max(axis=0) - corners.min(axis=0)
    return RobotConfig(
        mass_kg=float(plant.CalcTotalMass(context, [instance])),
        com_height_m=float(plant.CalcCenterOfMassPositionInWorld(context, [instance])[2]),
        foot_length_m=float(span[0]), foot_width_m=float(span[1]),
    ).validate("lipm_model")
