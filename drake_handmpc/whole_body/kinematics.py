"""Everything one controller tick needs from the plant, computed once per tick.

``RobotFrames`` resolves the plant lookups once (at construction);
``compute_kinematics`` fills a ``TickKinematics`` from a plant context whose state
is already set. All quantities are expressed in the world frame W; Jacobians are
with respect to the generalized velocities v (``JacobianWrtVariable.kV``), and
spatial rows are ordered ``[angular; translational]`` as in Drake.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import require_finite_array

FEET = ("left", "right")


@dataclasses.dataclass(frozen=True)
class RobotFrames:
    """Plant handles the controller needs, resolved once.

    Attributes:
        model_instance: the humanoid's ModelInstanceIndex (CoM quantities use it only).
        sole_frames: (left, right) sole frames, z up, x forward.
        pelvis_frame, torso_frame: body frames of ``pelvis`` and ``torso``.
        palm_frame: the palm frame of the contact hand.
        sole_corners_S: (4, 3) corner points of a sole in its sole frame, in metres
            (the same for both feet).
        actuated_q_index, actuated_v_index: (na,) position and velocity indices of
            each actuator's joint, in actuator order.
        base_v_index: (nv - na,) velocity indices with no actuator (the floating base).
        effort_limits: (na,) effort limit of each actuator, in N m.
        joint_damping: (nv,) viscous damping of each velocity's joint, in N m s / rad
            (the plant applies ``-d v``; the controller's dynamics include it).
        base_translation_v_index: (3,) velocity indices of the pelvis' translational
            velocity in world, or None if the pelvis is not a quaternion floating base.
        base_rotation_v_index: (3,) the same for its angular velocity in world.
        total_mass: the humanoid's mass, in kg.
        centroidal_shortcut: True when the humanoid is exactly the pelvis' subtree, so
            the CoM Jacobian and bias are the translational base rows of M and C(q, v) v
            divided by the mass (Newton: those rows are the rate of linear momentum) and
            tau_g = M_trans^T g. Checked numerically at construction against Drake's
            CoM and gravity functions; False selects the general Drake calls.
        gravity_W: (3,) the plant's gravity vector, m/s^2.
        pelvis_angular_jacobian: (3, nv) the pelvis' angular-velocity Jacobian when
            ``centroidal_shortcut`` (it then selects the base rotation velocities), else
            None.
        world_frame: the plant's world frame (looked up once, not per tick).
    """

    model_instance: object
    sole_frames: tuple
    pelvis_frame: object
    torso_frame: object
    palm_frame: object
    sole_corners_S: np.ndarray
    actuated_q_index: np.ndarray
    actuated_v_index: np.ndarray
    base_v_index: np.ndarray
    effort_limits: np.ndarray
    joint_damping: np.ndarray
    base_translation_v_index: np.ndarray | None
    base_rotation_v_index: np.ndarray | None
    total_mass: float
    centroidal_shortcut: bool
    gravity_W: np.ndarray
    pelvis_angular_jacobian: np.ndarray | None = None
    world_frame: object = None

    @staticmethod
    def from_plant(plant, sole_corners_S, hand: str = "right",
                   model_instance_name: str = "humanoid") -> RobotFrames:
        """Resolves the pinned humanoid names (DESIGN: ``left_sole``, ``pelvis``, ...).

        Args:
            plant: a finalized MultibodyPlant holding the humanoid.
            hand: "left" or "right", the hand that makes the contact.
            sole_corners_S: (4, 3) sole corners (the contact points) in the sole frame,
                in metres.
            model_instance_name: name of the humanoid's model instance.
        """
        if not plant.is_finalized():
            raise ConfigError("plant must be finalized before building the controller")
        if hand not in ("left", "right"):
            raise ConfigError(f"hand={hand!r} must be 'left' or 'right'")
        if not plant.HasModelInstanceNamed(model_instance_name):
            raise ConfigError(f"plant has no model instance named {model_instance_name!r}")
        instance = plant.GetModelInstanceByName(model_instance_name)
        sole_frames = tuple(plant.GetFrameByName(f"{side}_sole", instance) for side in FEET)
        pelvis = plant.GetBodyByName("pelvis", instance).body_frame()
        torso = plant.GetBodyByName("torso", instance).body_frame()
        palm = plant.GetFrameByName(f"{hand}_palm", instance)
        corners = require_finite_array("sole_corners_S", sole_corners_S, (4, 3))

        B = plant.MakeActuationMatrix()
        nv, na = B.shape
        if na == 0:
            raise ConfigError("plant has no actuators")
        actuated_v = np.empty(na, dtype=int)
        actuated_q = np.empty(na, dtype=int)
        efforts = np.empty(na)
        for a in range(na):
            actuator = plant.get_joint_actuator(plant.GetJointActuatorIndices()[a])
            joint = actuator.joint()
            if joint.num_velocities() != 1:
                raise ConfigError(f"actuated joint {joint.name()!r} is not 1-DoF")
            actuated_v[a] = joint.velocity_start()
            actuated_q[a] = joint.position_start()
            efforts[a] = actuator.effort_limit()
            if B[actuated_v[a], a] != 1.0:
                raise ConfigError(
                    f"actuator {actuator.name()!r} does not map 1:1 onto its joint velocity"
                )
        if not np.all(np.isfinite(efforts)) or np.any(efforts <= 0):
            raise ConfigError(f"every actuator needs a finite effort limit > 0, got {efforts}")
        base = np.setdiff1d(np.arange(nv), actuated_v)
        damping = np.zeros(nv)
        for joint_index in plant.GetJointIndices():
            joint = plant.get_joint(joint_index)
            if joint.num_velocities() > 0:
                start = joint.velocity_start()
                damping[start: start + joint.num_velocities()] = joint.default_damping_vector()
        pelvis_body = plant.GetBodyByName("pelvis", instance)
        rotation_index = translation_index = None
        if pelvis_body.is_floating_base_body() and pelvis_body.has_quaternion_dofs():
            start = pelvis_body.floating_velocities_start_in_v()
            rotation_index = np.arange(start, start + 3)
            translation_index = np.arange(start + 3, start + 6)
        context = plant.CreateDefaultContext()
        total_mass = float(plant.CalcTotalMass(context, [instance]))
        if not total_mass > 0.0:
            raise ConfigError(f"humanoid mass={total_mass!r} kg must be > 0")
        gravity = np.array(plant.gravity_field().gravity_vector(), dtype=float)
        shortcut = translation_index is not None and _shortcut_matches(
            plant, context, instance, translation_index, rotation_index, total_mass,
            pelvis_body.body_frame(), gravity,
        )
        pelvis_jacobian = None
        if shortcut:
            pelvis_jacobian = np.zeros((3, nv))
            pelvis_jacobian[np.arange(3), rotation_index] = 1.0
        return RobotFrames(
            model_instance=instance,
            sole_frames=sole_frames,
            pelvis_frame=pelvis,
            torso_frame=torso,
            palm_frame=palm,
            sole_corners_S=corners,
            actuated_q_index=actuated_q,
            actuated_v_index=actuated_v,
            base_v_index=base,
            effort_limits=efforts,
            joint_damping=damping,
            base_translation_v_index=translation_index,
            base_rotation_v_index=rotation_index,
            total_mass=total_mass,
            centroidal_shortcut=bool(shortcut),
            gravity_W=gravity,
            pelvis_angular_jacobian=pelvis_jacobian,
            world_frame=plant.world_frame(),
        )


def _shortcut_matches(plant, context, instance, translation_index, rotation_index, mass,
                      pelvis_frame, gravity) -> bool:
    """Whether base-row CoM and pelvis quantities equal Drake's at a generic state."""
    rng = np.random.default_rng(0)
    q = plant.GetPositions(context).copy()
    start = plant.GetBodyByName("pelvis", instance).floating_positions_start()
    quaternion = rng.normal(size=4)
    q[start: start + 4] = quaternion / np.linalg.norm(quaternion)
    mask = np.ones(q.size, dtype=bool)
    mask[start: start + 4] = False
    q[mask] += rng.uniform(-0.3, 0.3, int(mask.sum()))
    plant.SetPositions(context, q)
    plant.SetVelocities(context, rng.uniform(-1.0, 1.0, plant.num_velocities()))
    kV = JacobianWrtVariable.kV
    world = plant.world_frame()
    M = plant.CalcMassMatrix(context)
    Cv = plant.CalcBiasTerm(context)
    J_com = plant.CalcJacobianCenterOfMassTranslationalVelocity(
        context, [instance], kV, world, world
    )
    bias_com = plant.CalcBiasCenterOfMassTranslationalAcceleration(
        context, [instance], kV, world, world
    )
    tau_g = plant.CalcGravityGeneralizedForces(context)
    J_w = plant.CalcJacobianAngularVelocity(context, kV, pelvis_frame, world, world)
    selection = np.zeros_like(J_w)
    selection[np.arange(3), rotation_index] = 1.0
    # 1e-9 relative: both are exact identities, differences are round-off only.
    return bool(
        np.allclose(M[translation_index] / mass, J_com, atol=1e-9)
        and np.allclose(Cv[translation_index] / mass, bias_com, atol=1e-9)
        and np.allclose(J_w, selection, atol=1e-12)
        and np.allclose(M[translation_index].T @ gravity, tau_g, atol=1e-9 * mass)
    )


@dataclasses.dataclass
class TickKinematics:
    """Per-tick kinematic and dynamic quantities, all in the world frame W.

    Attributes (nv generalized velocities):
        q, v: plant positions and velocities.
        M: (nv, nv) mass matrix. bias: (nv,) C(q, v) v - tau_g(q) + d v (joint damping),
            so the dynamics read ``M vdot + bias = B u + sum J^T f``. tau_g: (nv,)
            gravity generalized forces.
        J_feet: (2, 6, nv) spatial Jacobians of the sole frames (left, right).
        Jdv_feet: (2, 6) their bias spatial accelerations Jdot v.
        R_WS: (2, 3, 3) sole orientations; p_WS: (2, 3) sole origins in m;
        V_WS: (2, 6) sole spatial velocities.
        J_hand, Jdv_hand: (3, nv), (3,) translational Jacobian / bias of the palm point.
        p_WH, v_WH: (3,) palm position in m and velocity in m/s.
        J_com, Jdv_com, p_WCcm, v_WCcm: the humanoid CoM's, same shapes.
        J_pelvis, Jdv_pelvis: (3, nv), (3,) angular Jacobian / bias of the pelvis.
        R_WP, w_WP: pelvis orientation and angular velocity in rad/s.
        J_torso, Jdv_torso, R_WT, w_WT: the same for the torso.
    """

    q: np.ndarray
    v: np.ndarray
    M: np.ndarray
    bias: np.ndarray
    tau_g: np.ndarray
    J_feet: np.ndarray
    Jdv_feet: np.ndarray
    R_WS: np.ndarray
    p_WS: np.ndarray
    V_WS: np.ndarray
    J_hand: np.ndarray
    Jdv_hand: np.ndarray
    p_WH: np.ndarray
    v_WH: np.ndarray
    J_com: np.ndarray
    Jdv_com: np.ndarray
    p_WCcm: np.ndarray
    v_WCcm: np.ndarray
    J_pelvis: np.ndarray
    Jdv_pelvis: np.ndarray
    R_WP: np.ndarray
    w_WP: np.ndarray
    J_torso: np.ndarray
    Jdv_torso: np.ndarray
    R_WT: np.ndarray
    w_WT: np.ndarray
    # Set once the centroidal shortcut's constant pelvis rows are in J_pelvis / Jdv_pelvis.
    pelvis_constants_written: bool = False

    @staticmethod
    def allocate(nq: int, nv: int) -> TickKinematics:
        """Zero buffers of the right shapes."""
        z3 = lambda: np.zeros(3)  # noqa: E731
        return TickKinematics(
            q=np.zeros(nq), v=np.zeros(nv), M=np.zeros((nv, nv)), bias=np.zeros(nv),
            tau_g=np.zeros(nv), J_feet=np.zeros((2, 6, nv)), Jdv_feet=np.zeros((2, 6)),
            R_WS=np.tile(np.eye(3), (2, 1, 1)), p_WS=np.zeros((2, 3)), V_WS=np.zeros((2, 6)),
            J_hand=np.zeros((3, nv)), Jdv_hand=z3(), p_WH=z3(), v_WH=z3(),
            J_com=np.zeros((3, nv)), Jdv_com=z3(), p_WCcm=z3(), v_WCcm=z3(),
            J_pelvis=np.zeros((3, nv)), Jdv_pelvis=z3(), R_WP=np.eye(3), w_WP=z3(),
            J_torso=np.zeros((3, nv)), Jdv_torso=z3(), R_WT=np.eye(3), w_WT=z3(),
        )


_ZERO3 = np.zeros(3)


def compute_kinematics(plant, plant_context, frames: RobotFrames, out: TickKinematics,
                       q=None, v=None, with_hand: bool = True, x=None) -> None:
    """Fills ``out`` from ``plant_context``.

    Args:
        plant: the finalized MultibodyPlant.
        plant_context: its context. If ``x`` or both ``q`` and ``v`` are given they are
            set here, otherwise the context's state is used as it is.
        frames: handles from ``RobotFrames.from_plant``.
        out: buffers from ``TickKinematics.allocate``; overwritten.
        q, v: optional positions and velocities (already validated finite), rad, m, m/s.
        with_hand: also the palm quantities (skip them while the hand is idle; they are
            then left as they were).
        x: optional ``[q; v]`` (already validated finite), set with one call (the 1 kHz
            controller's path); takes precedence over ``q`` and ``v``.
    """
    kV = JacobianWrtVariable.kV
    world = frames.world_frame if frames.world_frame is not None else plant.world_frame()
    if x is not None:
        nq = out.q.shape[0]
        out.q[:] = x[:nq]
        out.v[:] = x[nq:]
        plant.SetPositionsAndVelocities(plant_context, x)
    elif q is None or v is None:
        out.q[:] = plant.GetPositions(plant_context)
        out.v[:] = plant.GetVelocities(plant_context)
    else:
        out.q[:] = q
        out.v[:] = v
        plant.SetPositions(plant_context, out.q)
        plant.SetVelocities(plant_context, out.v)
    v = out.v
    # Drake returns a fresh array: kept as it is (no copy into a buffer).
    M = out.M = plant.CalcMassMatrix(plant_context)
    Cv = plant.CalcBiasTerm(plant_context)
    if frames.centroidal_shortcut:
        # Uniform gravity on the whole tree: tau_g = m J_com^T g = M_trans^T g.
        start = int(frames.base_translation_v_index[0])  # 3 consecutive indices
        translation_rows = M[start: start + 3]
        np.matmul(frames.gravity_W, translation_rows, out=out.tau_g)
    else:
        out.tau_g[:] = plant.CalcGravityGeneralizedForces(plant_context)
    np.subtract(Cv, out.tau_g, out=out.bias)
    out.bias += frames.joint_damping * v

    for i, frame in enumerate(frames.sole_frames):
        J = plant.CalcJacobianSpatialVelocity(plant_context, kV, frame, _ZERO3, world, world)
        out.J_feet[i] = J
        out.Jdv_feet[i] = plant.CalcBiasSpatialAcceleration(
            plant_context, kV, frame, _ZERO3, world, world
        ).get_coeffs()
        X = frame.CalcPoseInWorld(plant_context).GetAsMatrix34()
        out.R_WS[i] = X[:, :3]
        out.p_WS[i] = X[:, 3]
    np.matmul(out.J_feet, v, out=out.V_WS)

    if with_hand:
        palm = frames.palm_frame
        out.J_hand[:] = plant.CalcJacobianTranslationalVelocity(
            plant_context, kV, palm, _ZERO3, world, world
        )
        out.Jdv_hand[:] = plant.CalcBiasTranslationalAcceleration(
            plant_context, kV, palm, _ZERO3, world, world
        ).ravel()
        out.p_WH[:] = palm.CalcPoseInWorld(plant_context).translation()
        out.v_WH[:] = out.J_hand @ v

    instances = [frames.model_instance]
    out.p_WCcm[:] = plant.CalcCenterOfMassPositionInWorld(plant_context, instances)
    if frames.centroidal_shortcut:
        # Rows of M and C v along the base translation are m J_com and m Jdot_com v.
        inverse_mass = 1.0 / frames.total_mass
        np.multiply(translation_rows, inverse_mass, out=out.J_com)
        np.multiply(Cv[start: start + 3], inverse_mass, out=out.Jdv_com)
        if not out.pelvis_constants_written:  # a constant selection and a zero bias
            out.J_pelvis[:] = frames.pelvis_angular_jacobian
            out.Jdv_pelvis.fill(0.0)
            out.pelvis_constants_written = True
        out.R_WP[:] = frames.pelvis_frame.CalcRotationMatrixInWorld(plant_context).matrix()
        rotation = int(frames.base_rotation_v_index[0])  # 3 consecutive indices
        out.w_WP[:] = v[rotation: rotation + 3]
        oriented = ((frames.torso_frame, out.J_torso, out.Jdv_torso, out.R_WT, out.w_WT),)
    else:
        out.J_com[:] = plant.CalcJacobianCenterOfMassTranslationalVelocity(
            plant_context, instances, kV, world, world
        )
        out.Jdv_com[:] = plant.CalcBiasCenterOfMassTranslationalAcceleration(
            plant_context, instances, kV, world, world
        )
        oriented = (
            (frames.pelvis_frame, out.J_pelvis, out.Jdv_pelvis, out.R_WP, out.w_WP),
            (frames.torso_frame, out.J_torso, out.Jdv_torso, out.R_WT, out.w_WT),
        )
    np.matmul(out.J_com, v, out=out.v_WCcm)

    for frame, J_out, Jdv_out, R_out, w_out in oriented:
        J_out[:] = plant.CalcJacobianAngularVelocity(plant_context, kV, frame, world, world)
        Jdv_out[:] = plant.CalcBiasSpatialAcceleration(
            plant_context, kV, frame, _ZERO3, world, world
        ).rotational()
        R_out[:] = frame.CalcRotationMatrixInWorld(plant_context).matrix()
        np.matmul(J_out, v, out=w_out)
