"""The controller's own rigid-body model: Pinocchio, from ``humanoid.urdf``.

``PinocchioModel`` loads the URDF that ``models/make_humanoid.py`` writes beside the SDF
(the same tree: links, inertias, joints), takes the rotor (reflected) inertias from the
plant's actuators, and maps its coordinates onto the plant's once, at construction.
``PinocchioModel.compute`` then fills the same ``TickKinematics`` as
``kinematics.compute_kinematics`` (Drake's path, kept as the reference) in a handful of
compiled calls: one ``computeAllTerms`` (mass matrix, nonlinear effects, joint
Jacobians, CoM), one second-order forward kinematics for the frames' ``Jdot v``, and a
Jacobian per frame.

Coordinates. Drake's floating base has ``q = [quaternion (w, x, y, z); p_WB]`` and
``v = [w_WB; v_WB]``, both velocities in the world frame; Pinocchio's free flyer has
``q = [p_WB; quaternion (x, y, z, w)]`` and ``v = [v_B; w_B] = [R^T v_WB; R^T w_WB]``
(body frame), and its joints may come in another order. With ``v_pin = S v_drake``
(S: the joint permutation and ``R^T`` on the base blocks):

- ``M_drake = S^T M_pin S`` and generalized forces map as ``tau_drake = S^T tau_pin``;
- ``vdot_pin = S vdot_drake + c`` with ``c = Sdot v_drake``: ``R^T`` turns as the
  body does, so ``c = [-w_B x v_B; 0]`` on the base and zero on the joints. The Drake
  bias ``C v - tau_g`` is therefore ``S^T rnea(q, v_pin, c)`` (Pinocchio's nonlinear
  effects plus ``M_pin c``), and a frame's ``Jdot v`` in Drake's coordinates is its
  classical acceleration at ``vdot_pin = c``: ``J_pin c + Jdot_pin v_pin``;
- a frame Jacobian is ``J_drake = J_pin S`` (rows reordered to Drake's
  ``[angular; translational]``).

The construction compares the model with the plant at a seeded random state (mass
matrix, bias and the sole Jacobians) and refuses a model that does not match.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.whole_body.kinematics import RobotFrames, TickKinematics

# The construction check's tolerance: both models are exact, so only round-off differs
# (the mass matrix's entries are at most ~10 kg m^2 here; 1e-9 leaves ~1e6 ulps).
MATCH_TOLERANCE = 1e-9


def humanoid_urdf_path() -> str:
    """Absolute path of ``humanoid.urdf`` beside the shipped SDF."""
    from drake_handmpc.stations.humanoid import HUMANOID_SDF

    return str(Path(HUMANOID_SDF).with_suffix(".urdf"))


def _import_pinocchio():
    try:
        import pinocchio
    except ImportError as exc:  # an optional extra: its absence is one line
        raise ConfigError("whole_body.dynamics: pinocchio needs the optional 'pin' package "
                          f"(pip install \"drake_handmpc[pinocchio]\"): {exc}") from None
    return pinocchio


@dataclasses.dataclass
class PinocchioData:
    """Per-context scratch of ``PinocchioModel.compute`` (Pinocchio's Data and buffers)."""

    data: object
    q: np.ndarray  # (nq,) Pinocchio positions
    v: np.ndarray  # (nv,) Pinocchio velocities (body-frame base)
    c: np.ndarray  # (nv,) Sdot v_drake in Pinocchio coordinates
    S: np.ndarray  # (nv, nv) v_pin = S v_drake; only its base block changes

    def __deepcopy__(self, memo):
        # Scratch only: a copied context gets fresh buffers (Pinocchio's Data has no
        # deepcopy, and nothing in it carries state between ticks).
        return PinocchioData(
            data=self.data.copy(), q=self.q.copy(), v=self.v.copy(), c=self.c.copy(),
            S=self.S.copy())


class PinocchioModel:
    """The humanoid in Pinocchio, mapped onto a MultibodyPlant's coordinates.

    Args:
        plant: the finalized MultibodyPlant the controller drives. Its degrees of freedom
            must be exactly the humanoid's: a quaternion floating ``pelvis`` and
            revolute joints (other model instances welded).
        frames: the plant's ``RobotFrames`` (the frames the tasks use).
        urdf_path: the humanoid's URDF (default: ``humanoid.urdf`` beside the SDF).

    Raises:
        ConfigError: a plant this model cannot serve, or a URDF whose dynamics differ
            from the plant's by more than ``MATCH_TOLERANCE``.
    """

    def __init__(self, plant, frames: RobotFrames, urdf_path: str | None = None):
        pin = _import_pinocchio()
        self._pin = pin
        urdf_path = humanoid_urdf_path() if urdf_path is None else str(urdf_path)
        if not Path(urdf_path).is_file():
            raise ConfigError(f"humanoid URDF {urdf_path!r} does not exist")
        if frames.base_rotation_v_index is None or not frames.centroidal_shortcut:
            raise ConfigError("the 'pinocchio' dynamics need the humanoid on a quaternion "
                              "floating base and no other degrees of freedom in the plant")
        model = pin.buildModelFromUrdf(urdf_path, pin.JointModelFreeFlyer())
        nq, nv = plant.num_positions(), plant.num_velocities()
        if (model.nq, model.nv) != (nq, nv):
            raise ConfigError(f"URDF {urdf_path!r} has nq, nv = {model.nq}, {model.nv}; the "
                              f"plant has {nq}, {nv}")
        instance = frames.model_instance
        pelvis = plant.GetBodyByName("pelvis", instance)
        q_base = pelvis.floating_positions_start()
        v_base = pelvis.floating_velocities_start_in_v()
        # q_pin = x[q_index]: p_WB, then the quaternion's (x, y, z), then w.
        q_index = np.empty(nq, dtype=int)
        q_index[0:3] = q_base + np.arange(4, 7)
        q_index[3:6] = q_base + np.arange(1, 4)
        q_index[6] = q_base
        # v_pin = S v_drake; the joints' part is a permutation, the base's R^T blocks.
        v_index = np.empty(nv, dtype=int)
        v_index[0:3] = v_base + np.arange(3, 6)  # v_B from v_WB
        v_index[3:6] = v_base + np.arange(0, 3)  # w_B from w_WB
        armature = np.zeros(nv)
        reflected = {}
        for actuator_index in plant.GetJointActuatorIndices():
            actuator = plant.get_joint_actuator(actuator_index)
            reflected[actuator.joint().name()] = actuator.default_reflected_inertia()
        for joint_id in range(2, model.njoints):  # 0: universe, 1: the free flyer
            name = model.names[joint_id]
            if not plant.HasJointNamed(name, instance):
                raise ConfigError(f"URDF joint {name!r} is not in the plant")
            joint = plant.GetJointByName(name, instance)
            if joint.num_velocities() != 1 or model.joints[joint_id].nv != 1:
                raise ConfigError(f"joint {name!r} is not 1-DoF in both models")
            q_index[model.joints[joint_id].idx_q] = joint.position_start()
            v_index[model.joints[joint_id].idx_v] = joint.velocity_start()
            armature[model.joints[joint_id].idx_v] = reflected.get(name, 0.0)
        if np.unique(q_index).size != nq or np.unique(v_index).size != nv:
            raise ConfigError(f"URDF {urdf_path!r} does not cover the plant's coordinates")
        model.armature = armature
        # The controller adds the plant's joint damping itself (TickKinematics.bias).
        model.damping = np.zeros(nv)
        self.model = model
        self.nq, self.nv = nq, nv
        self._q_index = q_index
        self._nq_drake = nq
        # x holds [q; v]: read both with one index.
        self._x_q_index = q_index
        self._x_v_index = nq + v_index
        self._v_base = v_base
        # S's constant part: ones of the joint permutation (columns in Drake order).
        S = np.zeros((nv, nv))
        joints = np.arange(6, nv)
        S[joints, v_index[6:]] = 1.0
        self._S_template = S
        # S's base blocks: rows v_B (0:3) on the v_WB columns, rows w_B (3:6) on the
        # w_WB columns, each R^T; written row-major as R^T's entries twice.
        rows = np.repeat(np.arange(6), 3)
        columns = np.concatenate([np.tile(v_base + np.arange(3, 6), 3),
                                  np.tile(v_base + np.arange(0, 3), 3)])
        self._S_rows, self._S_columns = rows, columns
        self._v_index = v_index
        # Frames the tasks read, resolved once.
        self._frame_ids = {}
        for name in ("left_sole", "right_sole", "torso", f"{_hand_of(frames)}_palm"):
            if not model.existFrame(name):
                raise ConfigError(f"URDF {urdf_path!r} has no frame {name!r}")
            self._frame_ids[name] = model.getFrameId(name)
        self._sole_ids = (self._frame_ids["left_sole"], self._frame_ids["right_sole"])
        # Stacked in this order per tick (see _FEET_ROWS, _TORSO_ROWS, _PALM_ROWS).
        palm = self._frame_ids[f"{_hand_of(frames)}_palm"]
        self._frame_ids_no_hand = (*self._sole_ids, self._frame_ids["torso"])
        self._frame_ids_with_hand = (*self._frame_ids_no_hand, palm)
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._translation_start = int(frames.base_translation_v_index[0])
        self._rotation_start = int(frames.base_rotation_v_index[0])
        self._torso_id = self._frame_ids["torso"]
        self._palm_id = self._frame_ids[f"{_hand_of(frames)}_palm"]
        self._frames = frames
        self._check_against(plant)

    # ------------------------------------------------------------------ scratch
    def allocate(self) -> PinocchioData:
        """Fresh per-context scratch (keep it in a cache entry)."""
        return PinocchioData(
            data=self.model.createData(), q=np.zeros(self.nq), v=np.zeros(self.nv),
            c=np.zeros(self.nv), S=self._S_template.copy())

    # ------------------------------------------------------------------ the tick
    def compute(self, x: np.ndarray, scratch: PinocchioData, out: TickKinematics,
                with_hand: bool = True) -> None:
        """Fills ``out`` (all of ``TickKinematics``, in the plant's coordinates) at the
        plant state ``x = [q; v]`` (finite, unit quaternion; the controller checks).

        ``with_hand`` False leaves the palm quantities as they were (the hand is idle).
        """
        pin = self._pin
        model, data = self.model, scratch.data
        nq = self.nq
        frames = self._frames
        out.q[:] = x[:nq]
        out.v[:] = x[nq:]
        v = out.v
        q_pin = scratch.q
        np.take(x, self._x_q_index, out=q_pin)
        # R_WB from the (unit) quaternion (Pinocchio's order x, y, z, w).
        R = _rotation_from_quaternion(*q_pin[3:7].tolist())
        v_pin = scratch.v
        np.take(x, self._x_v_index, out=v_pin)
        # [v_B; w_B] = R^T [v_WB; w_WB], as rows: [v_WB^T; w_WB^T] R.
        base = v_pin[0:6].reshape(2, 3)
        np.matmul(base, R, out=base)
        vx, vy, vz, wx, wy, wz = v_pin[0:6].tolist()
        c = scratch.c
        c[0:3] = (vy * wz - vz * wy, vz * wx - vx * wz, vx * wy - vy * wx)  # -w_B x v_B
        S = scratch.S
        S[self._S_rows, self._S_columns] = np.concatenate((R, R), axis=1).T.ravel()

        pin.computeAllTerms(model, data, q_pin, v_pin)
        # Frame accelerations at vdot_pin = c: J_pin c + Jdot_pin v_pin (classical).
        pin.forwardKinematics(model, data, q_pin, v_pin, c)
        pin.updateFramePlacements(model, data)
        # Mass matrix and bias in Drake's coordinates: S^T M S, S^T (nle + M c).
        M_pin = data.M
        M = out.M = S.T @ (M_pin @ S)
        bias_drake = S.T @ (data.nle + M_pin[:, 0:3] @ c[0:3])
        start = self._translation_start
        translation_rows = M[start: start + 3]
        np.matmul(frames.gravity_W, translation_rows, out=out.tau_g)
        np.add(bias_drake, frames.joint_damping * v, out=out.bias)

        # The frames' Jacobians (rows [translational; angular] per frame, Pinocchio's
        # order) in one product with S, then each reordered into its buffer.
        ids = self._frame_ids_with_hand if with_hand else self._frame_ids_no_hand
        lwa = self._lwa
        J_pin = np.concatenate([pin.getFrameJacobian(model, data, i, lwa) for i in ids])
        J = J_pin @ S
        A = np.concatenate([pin.getFrameClassicalAcceleration(model, data, i, lwa).vector
                            for i in ids])
        V = J @ v
        nv = self.nv
        np.take(J, _FEET_ROWS, axis=0, out=out.J_feet.reshape(12, nv))
        np.take(A, _FEET_ROWS, out=out.Jdv_feet.reshape(12))
        np.take(V, _FEET_ROWS, out=out.V_WS.reshape(12))
        oMf = data.oMf
        for i, frame_id in enumerate(self._sole_ids):
            placement = oMf[frame_id]
            out.R_WS[i] = placement.rotation
            out.p_WS[i] = placement.translation
        out.J_torso[:] = J[_TORSO_ROWS]
        out.Jdv_torso[:] = A[_TORSO_ROWS]
        out.w_WT[:] = V[_TORSO_ROWS]
        out.R_WT[:] = oMf[self._torso_id].rotation
        if with_hand:
            out.J_hand[:] = J[_PALM_ROWS]
            out.Jdv_hand[:] = A[_PALM_ROWS]
            out.v_WH[:] = V[_PALM_ROWS]
            out.p_WH[:] = oMf[self._palm_id].translation

        # CoM: the translational base rows (RobotFrames.centroidal_shortcut, which this
        # model requires): J_com = M_trans / m, Jdot_com v = (C v)_trans / m.
        inverse_mass = 1.0 / frames.total_mass
        np.multiply(translation_rows, inverse_mass, out=out.J_com)
        out.Jdv_com[:] = (bias_drake[start: start + 3] + out.tau_g[start: start + 3]) * (
            inverse_mass)
        out.p_WCcm[:] = data.com[0]
        np.matmul(out.J_com, v, out=out.v_WCcm)
        if not out.pelvis_constants_written:  # a constant selection and a zero bias
            out.J_pelvis[:] = frames.pelvis_angular_jacobian
            out.Jdv_pelvis.fill(0.0)
            out.pelvis_constants_written = True
        out.R_WP[:] = R
        rotation = self._rotation_start
        out.w_WP[:] = v[rotation: rotation + 3]

    # ------------------------------------------------------------- construction
    def _check_against(self, plant) -> None:
        """Raises ConfigError unless M, bias and the sole Jacobians match the plant at a
        seeded random state (the full comparison lives in the tests)."""
        from drake_handmpc.whole_body.kinematics import compute_kinematics

        rng = np.random.default_rng(0)
        context = plant.CreateDefaultContext()
        x = random_state(plant, self._frames, rng)
        reference = TickKinematics.allocate(self.nq, self.nv)
        compute_kinematics(plant, context, self._frames, reference, x=x)
        mine = TickKinematics.allocate(self.nq, self.nv)
        self.compute(x, self.allocate(), mine)
        for name in ("M", "bias", "J_feet", "Jdv_feet", "J_hand", "J_torso"):
            error = float(np.max(np.abs(getattr(mine, name) - getattr(reference, name))))
            if not error <= MATCH_TOLERANCE * max(1.0, float(np.max(np.abs(
                    getattr(reference, name))))):
                raise ConfigError(
                    f"the Pinocchio model ({self.model.name!r}) differs from the plant: "
                    f"max |{name} error| = {error:.3g}; regenerate the URDF with "
                    "models/make_humanoid.py or use dynamics: drake")


def random_state(plant, frames: RobotFrames, rng, joint_range: float = 0.5,
                 velocity_range: float = 2.0) -> np.ndarray:
    """A random plant state ``[q; v]``: a uniformly random unit quaternion, the base
    position and the joints uniform in +- ``joint_range`` (m, rad) about the default,
    the velocities uniform in +- ``velocity_range`` (m/s, rad/s)."""
    nq, nv = plant.num_positions(), plant.num_velocities()
    q = plant.GetPositions(plant.CreateDefaultContext()).copy()
    pelvis = plant.GetBodyByName("pelvis", frames.model_instance)
    start = pelvis.floating_positions_start()
    quaternion = rng.normal(size=4)
    mask = np.ones(nq, dtype=bool)
    mask[start: start + 4] = False
    q[mask] += rng.uniform(-joint_range, joint_range, int(mask.sum()))
    q[start: start + 4] = quaternion / np.linalg.norm(quaternion)
    v = rng.uniform(-velocity_range, velocity_range, nv)
    return np.concatenate([q, v])


# Rows of the stacked frame quantities ([translational; angular] per frame; frames
# left sole, right sole, torso, palm): Drake's [angular; translational] sole rows, the
# torso's angular rows, the palm's translational rows.
_FEET_ROWS = np.array([3, 4, 5, 0, 1, 2, 9, 10, 11, 6, 7, 8])
_TORSO_ROWS = slice(15, 18)
_PALM_ROWS = slice(18, 21)


def _hand_of(frames: RobotFrames) -> str:
    name = frames.palm_frame.name()
    return name[: -len("_palm")]


def _rotation_from_quaternion(x: float, y: float, z: float, w: float) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    return np.array([
        [1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)],
        [2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)],
        [2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)],
    ])


