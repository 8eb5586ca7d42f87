"""The controller's Pinocchio model against the MultibodyPlant it controls.

Every quantity a tick reads (mass matrix, bias ``C v - tau_g + d v``, the sole, palm,
torso and CoM Jacobians and their ``Jdot v``, poses and velocities) is compared with
Drake's own calls (``kinematics.compute_kinematics``, the reference path) on seeded
random states; the coordinate map between Drake's floating base (quaternion w first,
world-frame velocities) and Pinocchio's free flyer (body-frame velocities) is tested on
its own.
"""

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from pydrake.multibody.plant import MultibodyPlant

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.hand.command import HandCommand
from drake_handmpc.stations import humanoid
from drake_handmpc.whole_body.config import WholeBodyControllerConfig
from drake_handmpc.whole_body.controller import HandMode, WholeBodyController
from drake_handmpc.whole_body.kinematics import RobotFrames, TickKinematics, compute_kinematics
from drake_handmpc.whole_body.pinocchio_kinematics import (
    PinocchioModel,
    humanoid_urdf_path,
    random_state,
)

CORNERS = humanoid.SOLE_CORNERS_IN_SOLE


@pytest.fixture(scope="module")
def setup():
    plant = MultibodyPlant(0.001)
    humanoid.add_humanoid(plant)
    plant.Finalize()
    frames = RobotFrames.from_plant(plant, CORNERS)
    return plant, frames, PinocchioModel(plant, frames)


@pytest.mark.parametrize("seed", range(4))
def test_every_tick_quantity_matches_the_plant(setup, seed):
    plant, frames, model = setup
    rng = np.random.default_rng(seed)
    context = plant.CreateDefaultContext()
    nq, nv = plant.num_positions(), plant.num_velocities()
    # Far from nominal: joints +-0.8 rad, velocities +-3 (rad)/s, any base orientation.
    x = random_state(plant, frames, rng, joint_range=0.8, velocity_range=3.0)
    reference = TickKinematics.allocate(nq, nv)
    compute_kinematics(plant, context, frames, reference, x=x)
    mine = TickKinematics.allocate(nq, nv)
    model.compute(x, model.allocate(), mine)
    compared = 0
    for field in dataclasses.fields(TickKinematics):
        expected = getattr(reference, field.name)
        if not isinstance(expected, np.ndarray):
            continue
        # 1e-9 absolute on quantities of order 1-100 (M's entries reach ~10 kg m^2,
        # the bias ~1e3 N): two exact recursions that differ by round-off only.
        np.testing.assert_allclose(getattr(mine, field.name), expected, rtol=0, atol=1e-9,
                                   err_msg=field.name)
        compared += 1
    assert compared == 26  # every array of TickKinematics, none skipped
    # Drake's own bias and gravity, independently of the reference path's arithmetic.
    plant.SetPositionsAndVelocities(context, x)
    expected_bias = (plant.CalcBiasTerm(context) - plant.CalcGravityGeneralizedForces(context)
                     + frames.joint_damping * x[nq:])
    np.testing.assert_allclose(mine.bias, expected_bias, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mine.M, plant.CalcMassMatrix(context), rtol=0, atol=1e-9)


def test_coordinate_map_between_drake_and_pinocchio(setup):
    """q: [w x y z | p] -> [p | x y z w]; v: [w_W | v_W] -> [R^T v_W | R^T w_W]; joints by
    name. Checked on the pelvis pose, a joint angle and the pelvis' spatial velocity."""
    plant, frames, model = setup
    rng = np.random.default_rng(7)
    x = random_state(plant, frames, rng)
    nq = plant.num_positions()
    scratch = model.allocate()
    model.compute(x, scratch, TickKinematics.allocate(nq, plant.num_velocities()))
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, x)
    pelvis = plant.GetBodyByName("pelvis")
    X_WP = pelvis.EvalPoseInWorld(context)
    V_WP = pelvis.EvalSpatialVelocityInWorld(context)
    data = model.model.createData()
    pin.forwardKinematics(model.model, data, scratch.q, scratch.v)
    np.testing.assert_allclose(data.oMi[1].rotation, X_WP.rotation().matrix(), atol=1e-14)
    np.testing.assert_allclose(data.oMi[1].translation, X_WP.translation(), atol=1e-14)
    velocity = pin.getVelocity(model.model, data, 1, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose(velocity.angular, V_WP.rotational(), atol=1e-13)
    np.testing.assert_allclose(velocity.linear, V_WP.translational(), atol=1e-13)
    knee = plant.GetJointByName("left_knee")
    joint_id = model.model.getJointId("left_knee")
    assert scratch.q[model.model.joints[joint_id].idx_q] == knee.get_angle(context)
    assert scratch.v[model.model.joints[joint_id].idx_v] == knee.get_angular_rate(context)
    # v_pin = S v_drake with S orthogonal on the base block.
    np.testing.assert_allclose(scratch.S @ x[nq:], scratch.v, atol=1e-14)
    np.testing.assert_allclose(scratch.S.T @ scratch.S, np.eye(plant.num_velocities()),
                               atol=1e-14)


def test_jdot_v_matches_finite_differences_of_the_jacobian(setup):
    """Jdot v of the palm from the model equals d/dt (J(q(t))) v by central differences
    along the motion (the quaternion integrated exactly with Drake's MapVelocityToQDot)."""
    plant, frames, model = setup
    rng = np.random.default_rng(3)
    x = random_state(plant, frames, rng)
    nq, nv = plant.num_positions(), plant.num_velocities()
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, x)
    qdot = plant.MapVelocityToQDot(context, x[nq:])
    h = 1e-6
    jacobians = []
    for sign in (-1.0, 1.0):
        shifted = x.copy()
        shifted[:nq] += sign * h * qdot
        start = plant.GetBodyByName("pelvis").floating_positions_start()
        shifted[start: start + 4] /= np.linalg.norm(shifted[start: start + 4])
        out = TickKinematics.allocate(nq, nv)
        model.compute(shifted, model.allocate(), out)
        jacobians.append(out.J_hand.copy())
    jdot_v = (jacobians[1] - jacobians[0]) / (2 * h) @ x[nq:]
    out = TickKinematics.allocate(nq, nv)
    model.compute(x, model.allocate(), out)
    # Central differences: O(h^2) truncation plus ~1e-16 / h round-off, both < 1e-6 here.
    np.testing.assert_allclose(out.Jdv_hand, jdot_v, atol=1e-6)


def test_a_urdf_that_differs_from_the_plant_is_refused(setup, tmp_path):
    plant, frames, _ = setup
    text = Path(humanoid_urdf_path()).read_text()
    assert text.count('<mass value="9"/>') == 1  # the pelvis
    path = tmp_path / "humanoid.urdf"
    path.write_text(text.replace('<mass value="9"/>', '<mass value="9.001"/>'))
    with pytest.raises(ConfigError, match="differs from the plant"):
        PinocchioModel(plant, frames, urdf_path=str(path))
    missing = tmp_path / "missing.urdf"
    with pytest.raises(ConfigError, match="does not exist"):
        PinocchioModel(plant, frames, urdf_path=str(missing))
    shutil.copy(humanoid_urdf_path(), tmp_path / "same.urdf")
    PinocchioModel(plant, frames, urdf_path=str(tmp_path / "same.urdf"))  # accepted


def test_a_welded_humanoid_is_refused():
    plant = MultibodyPlant(0.001)
    humanoid.add_humanoid(plant)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("pelvis"))
    plant.Finalize()
    frames = RobotFrames.from_plant(plant, CORNERS)
    with pytest.raises(ConfigError, match="floating base"):
        PinocchioModel(plant, frames)
    with pytest.raises(ConfigError, match="floating base"):
        WholeBodyController(plant, WholeBodyControllerConfig(dynamics="pinocchio"),
                            plant.GetPositions(plant.CreateDefaultContext()), CORNERS,
                            hand="right")


@pytest.mark.parametrize("hand_force_mode", ["feedback", "in_qp"])
def test_controller_ticks_agree_between_the_two_dynamics(setup, hand_force_mode):
    """The same tick with either dynamics: actuation equal to round-off, in every hand
    mode (the hand rows and the in_qp contact included)."""
    plant, frames, _ = setup
    q0 = humanoid.nominal_positions(plant)
    controllers = [
        WholeBodyController(plant, WholeBodyControllerConfig(
            dynamics=dynamics, hand_force_mode=hand_force_mode), q0, CORNERS, hand="right")
        for dynamics in ("drake", "pinocchio")
    ]
    rng = np.random.default_rng(5)
    nq = plant.num_positions()
    for mode in HandMode:
        x = np.r_[q0, np.zeros(plant.num_velocities())]
        x[7:nq] += rng.normal(0.0, 0.05, nq - 7)
        x[nq:] = rng.normal(0.0, 0.2, plant.num_velocities())
        com = np.r_[0.0, 0.0, 0.75, rng.normal(0.0, 0.1, 6)]
        actuations = []
        for controller in controllers:
            context = controller.CreateDefaultContext()
            controller.GetInputPort("robot_state").FixValue(context, x)
            controller.GetInputPort("com_desired").FixValue(context, com)
            controller.GetInputPort("hand_command").FixValue(context, HandCommand(
                mode=mode, target_W=np.array([0.3, -0.2, 1.0]),
                force_desired_W=np.array([-30.0, 0.0, 0.0])))
            controller.GetInputPort("hand_force_measured").FixValue(context, [-25.0, 1.0, 0])
            context.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(context))
            status = controller.GetOutputPort("controller_status").Eval(context)
            assert status.failure_count == 0
            actuations.append(controller.GetOutputPort("actuation").Eval(context).copy())
        # Torques up to ~300 N m from inputs equal to ~1e-12: 1e-6 N m leaves the QP's
        # conditioning (~1e4) plenty of room.
        np.testing.assert_allclose(actuations[1], actuations[0], rtol=0, atol=1e-6,
                                   err_msg=str(mode))


def test_a_cloned_context_ticks_on_its_own_pinocchio_data(setup):
    """Context copies (sweeps, the simulator) get their own Pinocchio Data and tick alike."""
    plant, _, _ = setup
    q0 = humanoid.nominal_positions(plant)
    controller = WholeBodyController(
        plant, WholeBodyControllerConfig(dynamics="pinocchio"), q0, CORNERS, hand="right")
    context = controller.CreateDefaultContext()
    controller.GetInputPort("robot_state").FixValue(
        context, np.r_[q0, np.zeros(plant.num_velocities())])
    controller.GetInputPort("com_desired").FixValue(context, np.r_[0.0, 0.0, 0.75, np.zeros(6)])
    clone = context.Clone()
    for each in (context, clone):
        each.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(each))
    np.testing.assert_array_equal(controller.GetOutputPort("actuation").Eval(clone),
                                  controller.GetOutputPort("actuation").Eval(context))
    assert (controller._get_scratch(clone).dynamics_data.data
            is not controller._get_scratch(context).dynamics_data.data)
