"""Every whole-body task's J and Jdot v against finite differences, and a task added in
one file (tests/wbc_joint_task.py) plus one configuration field."""

import dataclasses

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from wbc_joint_task import JointTargetTaskConfig  # tests/wbc_joint_task.py

from drake_handmpc.core.checks import validate_fields
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.hand.command import HandCommand
from drake_handmpc.stations import humanoid
from drake_handmpc.whole_body import tasks as task_lib
from drake_handmpc.whole_body.config import WholeBodyControllerConfig
from drake_handmpc.whole_body.controller import WholeBodyController
from drake_handmpc.whole_body.kinematics import RobotFrames, TickKinematics, compute_kinematics
from drake_handmpc.whole_body.support import RIGHT, SupportPhase

CORNERS = humanoid.SOLE_CORNERS_IN_SOLE
STEP = 1e-6  # central differences: truncation ~STEP^2, round-off ~1e-16 / STEP


@dataclasses.dataclass
class ConfigWithJointTask(WholeBodyControllerConfig):
    """The one configuration entry the new task needs."""

    left_elbow_target: JointTargetTaskConfig = dataclasses.field(
        default_factory=JointTargetTaskConfig)


def _task_model(plant, q0, frames):
    """What the controller gives its tasks when it builds them."""
    return task_lib.TaskModel(
        plant=plant, frames=frames, q_nominal=q0, actuated_q_index=frames.actuated_q_index,
        actuated_v_index=frames.actuated_v_index,
        actuated_selection=plant.MakeActuationMatrix().T.copy())


@pytest.fixture(scope="module")
def setup():
    plant = MultibodyPlant(0.001)
    humanoid.add_humanoid(plant)
    plant.Finalize()
    q0 = humanoid.nominal_positions(plant)
    frames = RobotFrames.from_plant(plant, CORNERS, "right")
    model = _task_model(plant, q0, frames)
    config = ConfigWithJointTask(left_elbow_target=JointTargetTaskConfig(weight=1.0))
    tasks = [group.build(name, model) for name, group in config.task_groups()]
    return plant, q0, frames, tasks


def _random_state(plant, q0, rng):
    q = q0.copy()
    q[7:] += rng.normal(0.0, 0.2, q.size - 7)
    quaternion = np.array([1.0, 0.0, 0.0, 0.0]) + rng.normal(0.0, 0.2, 4)
    q[:4] = quaternion / np.linalg.norm(quaternion)
    return q, rng.normal(0.0, 0.5, plant.num_velocities())


def _moved(plant, context, q, dv):
    """q moved by generalized velocity dv for unit time: q + N(q) dv, quaternion renormed."""
    plant.SetPositions(context, q)
    moved = q + plant.MapVelocityToQDot(context, dv)
    moved[:4] /= np.linalg.norm(moved[:4])
    return moved


def _rows_rate(task, plant, context, q_plus, q_minus, refs):
    """Central difference of the task's measured pose between q_minus and q_plus."""
    values = []
    for q in (q_plus, q_minus):
        plant.SetPositions(context, q)
        R, p = task.measure(plant, context, refs)
        values.append((None if R is None else np.asarray(R), None if p is None else
                       np.array(p, dtype=float).ravel()))
    (R1, p1), (R0, p0) = values
    rate = []
    if R1 is not None:
        # World-frame angular velocity: R(+) R(-)^T = exp(skew(2 h w)).
        rate.append(RotationMatrix(R1 @ R0.T).ToAngleAxis().angle()
                    * RotationMatrix(R1 @ R0.T).ToAngleAxis().axis() / (2 * STEP))
    if p1 is not None:
        rate.append((p1 - p0) / (2 * STEP))
    return np.concatenate(rate)


def _task_rows(task, plant, frames, q, v, refs):
    """The task's J and Jdot v rows as the controller computes them at (q, v) (in
    ``refs.plant_context`` when it is set, as the controller's references carry it)."""
    context = plant.CreateDefaultContext() if refs.plant_context is None else refs.plant_context
    kin = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
    compute_kinematics(plant, context, frames, kin, q=q, v=v)
    stack = task_lib.TaskStack.allocate(task.num_rows, plant.num_velocities())
    stack.append(task, kin, refs)
    return stack.J.copy(), stack.jdv.copy()


def _references():
    phase = SupportPhase(stance=(True, False), swing_foot=RIGHT,
                         touchdown_xy=np.array([0.1, -0.1]), liftoff_time_s=0.0,
                         touchdown_time_s=1.0)
    return task_lib.TickReferences(t=0.4, phase=phase, hand_tracking=True,
                                   com_desired=np.r_[0.0, 0.0, 0.8, np.zeros(6)],
                                   hand_target=np.array([0.3, -0.3, 1.0]))


TASK_NAMES = ["posture", "free_arm", "pelvis", "com", "swing_foot", "torso", "hand_position",
              "left_elbow_target"]


@pytest.mark.parametrize("name", TASK_NAMES)
def test_task_jacobian_and_bias_match_finite_differences(setup, name):
    """J against central differences of the task's pose over q (each velocity direction,
    the quaternion moved by N(q) and renormalized), and Jdot v against the difference of
    J v along q(t) = q + N(q) v t, on seeded random states far from nominal."""
    plant, q0, frames, tasks = setup
    (task,) = [task for task in tasks if task.name == name]
    refs = _references()
    context = plant.CreateDefaultContext()
    nv = plant.num_velocities()
    rng = np.random.default_rng(sum(map(ord, name)))
    for _ in range(2):
        q, v = _random_state(plant, q0, rng)
        J, jdv = _task_rows(task, plant, frames, q, v, refs)
        J_fd = np.column_stack([
            _rows_rate(task, plant, context, _moved(plant, context, q, STEP * e),
                       _moved(plant, context, q, -STEP * e), refs)
            for e in np.eye(nv)])
        assert J_fd.shape == J.shape
        # Measured: at most 1.9e-10 over all tasks (round-off of the differences).
        np.testing.assert_allclose(J, J_fd, rtol=0, atol=1e-8)
        q_plus, q_minus = _moved(plant, context, q, STEP * v), _moved(plant, context, q, -STEP * v)
        Jv_plus = _task_rows(task, plant, frames, q_plus, v, refs)[0] @ v
        Jv_minus = _task_rows(task, plant, frames, q_minus, v, refs)[0] @ v
        jdv_fd = (Jv_plus - Jv_minus) / (2 * STEP)
        # Measured: at most 2.4e-10, with |Jdot v| up to 1.1 (hand) on these states.
        np.testing.assert_allclose(jdv, jdv_fd, rtol=0, atol=1e-8)


def test_axis_error_turns_the_axis_onto_the_target():
    """exp(skew(e)) a = t for seeded random unit pairs (Drake's angle-axis rotation, an
    independent computation), |e| the angle between them, and e normal to a; aligned gives
    zero, opposed a rotation by pi."""
    from drake_handmpc.whole_body.tasks.hand_axis import axis_error, normal_pair

    rng = np.random.default_rng(7)
    for _ in range(20):
        a, t = (x / np.linalg.norm(x) for x in rng.normal(size=(2, 3)))
        e = axis_error(a, t)
        angle = np.linalg.norm(e)
        assert angle == pytest.approx(np.arccos(np.clip(a @ t, -1.0, 1.0)), abs=1e-12)
        R = RotationMatrix(AngleAxis(angle, e / angle)).matrix()
        np.testing.assert_allclose(R @ a, t, atol=1e-12)
        assert abs(e @ a) < 1e-12
        frame = np.vstack([normal_pair(a), a])
        np.testing.assert_allclose(frame @ frame.T, np.eye(3), atol=1e-12)
    a = np.array([0.0, 0.0, -1.0])
    np.testing.assert_array_equal(axis_error(a, a), np.zeros(3))
    opposed = axis_error(a, -a)
    assert np.linalg.norm(opposed) == pytest.approx(np.pi) and abs(opposed @ a) < 1e-12


def _palm_angular_velocity(plant, context, frames, q, v):
    """The palm's angular velocity in world at (q, v), rad/s."""
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    return plant.CalcJacobianSpatialVelocity(
        context, JacobianWrtVariable.kV, frames.palm_frame, np.zeros(3), plant.world_frame(),
        plant.world_frame())[:3] @ v


def test_hand_axis_rows_are_the_palm_angular_acceleration_normal_to_its_axis(setup):
    """The hand axis task's J is U J_w with J_w the palm's angular-velocity Jacobian from
    central differences of its rotation (U: the two directions normal to the hand's axis
    at the state), its Jdot v is U times the difference of J_w v along q(t), and a_des
    points the axis at -n: off by default, inactive without a normal."""
    from drake_handmpc.whole_body.tasks.hand_axis import HandAxisTaskConfig, normal_pair

    plant, q0, frames, _ = setup
    model = _task_model(plant, q0, frames)
    assert HandAxisTaskConfig().enabled is False
    task = HandAxisTaskConfig(enabled=True).build("hand_axis", model)
    refs = _references()
    assert not task.active(refs)  # no candidate normal
    refs.hand_normal = np.array([0.0, 1.0, 0.0])
    assert task.active(refs)
    assert not HandAxisTaskConfig().build("hand_axis", model).active(refs)
    context = plant.CreateDefaultContext()
    nv = plant.num_velocities()
    rng = np.random.default_rng(11)
    for _ in range(2):
        q, v = _random_state(plant, q0, rng)
        # As the controller calls it: the references carry a context at the tick's state.
        refs.plant_context = plant.CreateDefaultContext()
        J, jdv = _task_rows(task, plant, frames, q, v, refs)
        plant.SetPositions(context, q)
        axis = -frames.palm_frame.CalcRotationMatrixInWorld(context).matrix()[:, 2]
        U = normal_pair(axis)
        J_w_fd = np.column_stack([
            _rows_rate(task, plant, context, _moved(plant, context, q, STEP * e),
                       _moved(plant, context, q, -STEP * e), refs)
            for e in np.eye(nv)])
        np.testing.assert_allclose(J, U @ J_w_fd, rtol=0, atol=1e-8)

        q_plus, q_minus = _moved(plant, context, q, STEP * v), _moved(plant, context, q, -STEP * v)
        dw_fd = (_palm_angular_velocity(plant, context, frames, q_plus, v)
                 - _palm_angular_velocity(plant, context, frames, q_minus, v)) / (2 * STEP)
        np.testing.assert_allclose(jdv, U @ dw_fd, rtol=0, atol=1e-8)
        # At rest a_des / kp, taken back to world (it lies normal to the axis), is the
        # rotation vector that turns the axis onto -n (checked with Drake's angle-axis).
        plant.SetPositions(context, q)
        plant.SetVelocities(context, np.zeros(nv))
        _, _, a_des = task.rows(context, np.zeros(nv), refs.hand_normal)
        e = U.T @ a_des / task.kp
        angle = np.linalg.norm(e)
        assert angle > 0.1
        np.testing.assert_allclose(RotationMatrix(AngleAxis(angle, e / angle)).matrix() @ axis,
                                   -refs.hand_normal, atol=1e-9)


def _centroidal_momentum(plant, context, q, v):
    """Drake's angular momentum of the whole plant about its CoM at (q, v), kg m^2/s."""
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    p_G = plant.CalcCenterOfMassPositionInWorld(context)
    return plant.CalcSpatialMomentumInWorldAboutPoint(context, p_G).rotational()


def test_angular_momentum_rows_are_the_rate_of_drakes_centroidal_momentum(setup):
    """The momentum task's rows times the mass, J vdot + Jdot v, against the central
    difference of Drake's spatial momentum about the CoM along q(t) = q + N(q) v t,
    v(t) = v + vdot t, for seeded random states and accelerations far from nominal (an
    independent computation: Drake sums every body's momentum); its J v is Drake's
    momentum itself, and a_des is -kd times it (per kg). Off by default, and on only with
    the hand unless told otherwise."""
    from drake_handmpc.whole_body.tasks.angular_momentum import AngularMomentumTaskConfig

    plant, q0, frames, _ = setup
    model = _task_model(plant, q0, frames)
    assert AngularMomentumTaskConfig().enabled is False
    task = AngularMomentumTaskConfig(enabled=True, kd=7.0).build("angular_momentum", model)
    refs = _references()
    refs.hand_tracking = False
    assert not AngularMomentumTaskConfig().build("angular_momentum", model).active(refs)
    assert not task.active(refs)  # the hand idle
    assert AngularMomentumTaskConfig(enabled=True, with_hand_only=False).build(
        "angular_momentum", model).active(refs)
    refs.hand_in_contact = True
    assert task.active(refs)
    context = plant.CreateDefaultContext()
    mass = frames.total_mass
    rng = np.random.default_rng(23)
    for _ in range(3):
        q, v = _random_state(plant, q0, rng)
        vdot = rng.normal(0.0, 2.0, v.size)
        kin = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
        compute_kinematics(plant, plant.CreateDefaultContext(), frames, kin, q=q, v=v)
        stack = task_lib.TaskStack.allocate(3, plant.num_velocities())
        stack.append(task, kin, refs)
        J, jdv, a_des = stack.J[:3].copy(), stack.jdv[:3].copy(), stack.a_des[:3].copy()
        k = _centroidal_momentum(plant, context, q, v)
        assert np.linalg.norm(k) > 0.5
        np.testing.assert_allclose(mass * J @ v, k, rtol=0, atol=1e-10)
        np.testing.assert_allclose(task.momentum(kin), k, rtol=0, atol=1e-10)
        np.testing.assert_allclose(a_des, -7.0 * k / mass, rtol=0, atol=1e-12)
        h = 1e-6
        k_plus = _centroidal_momentum(plant, context, _moved(plant, context, q, h * v),
                                      v + h * vdot)
        k_minus = _centroidal_momentum(plant, context, _moved(plant, context, q, -h * v),
                                       v - h * vdot)
        kdot_fd = (k_plus - k_minus) / (2 * h)
        # Measured: at most 2.3e-9 N m (round-off of the differences), with |kdot| up to
        # 30 N m and |Adot v| up to 5.7 N m on these states.
        np.testing.assert_allclose(mass * (J @ vdot + jdv), kdot_fd, rtol=0, atol=1e-7)
    unlike_the_pelvis_tree = dataclasses.replace(frames, centroidal_shortcut=False)
    with pytest.raises(ConfigError, match="angular_momentum needs the humanoid"):
        AngularMomentumTaskConfig(enabled=True).build(
            "angular_momentum", dataclasses.replace(model, frames=unlike_the_pelvis_tree))


def test_angular_momentum_off_the_hand_ramps_with_drakes_momentum(setup):
    """With ``disturbance_momentum`` the task acts off the hand too: its rows are the
    hand's rows times a factor that is 0 up to that momentum per kg and 1 from twice
    it, linear between, the momentum being Drake's about the CoM (independent of the
    task's rows). Scaling a random state's velocity sweeps the momentum across the ramp."""
    from drake_handmpc.whole_body.tasks.angular_momentum import AngularMomentumTaskConfig

    plant, q0, frames, _ = setup
    model = _task_model(plant, q0, frames)
    threshold = 0.04
    task = AngularMomentumTaskConfig(enabled=True, disturbance_momentum=threshold).build(
        "angular_momentum", model)
    refs = _references()
    refs.hand_tracking = refs.hand_in_contact = False
    assert task.active(refs)
    with pytest.raises(ConfigError, match="angular_momentum.disturbance_momentum"):
        validate_fields(AngularMomentumTaskConfig(disturbance_momentum=-0.01),
                        "whole_body.angular_momentum")
    context = plant.CreateDefaultContext()
    mass = frames.total_mass
    q, v_unit = _random_state(plant, q0, np.random.default_rng(5))
    k_unit = np.linalg.norm(_centroidal_momentum(plant, context, q, v_unit)) / mass
    seen = set()
    for per_kg in (0.5 * threshold, 0.999 * threshold, 1.25 * threshold, 1.75 * threshold,
                   2.0 * threshold, 3.0 * threshold):
        v = v_unit * (per_kg / k_unit)
        expected = min(max(per_kg / threshold - 1.0, 0.0), 1.0)
        rows = []
        for hand in (False, True):
            refs.hand_in_contact = hand
            kin = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
            compute_kinematics(plant, plant.CreateDefaultContext(), frames, kin, q=q, v=v)
            stack = task_lib.TaskStack.allocate(3, plant.num_velocities())
            stack.append(task, kin, refs)
            rows.append((stack.J[:3].copy(), stack.jdv[:3].copy(), stack.a_des[:3].copy()))
        for off_hand, on_hand in zip(*rows, strict=True):
            np.testing.assert_allclose(off_hand, expected * on_hand, rtol=1e-9, atol=1e-14)
        assert np.abs(rows[1][0]).max() > 0.1  # the hand's rows are not zero
        seen.add(0.0 if expected == 0.0 else 1.0 if expected == 1.0 else 0.5)
    assert seen == {0.0, 0.5, 1.0}
    refs.hand_in_contact = False


def _desired_accelerations(plant, q0, config):
    controller = WholeBodyController(plant, config, q0, CORNERS, hand="right")
    context = controller.CreateDefaultContext()
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q0)
    com = plant.CalcCenterOfMassPositionInWorld(plant_context)
    controller.GetInputPort("robot_state").FixValue(
        context, np.r_[q0, np.zeros(plant.num_velocities())])
    controller.GetInputPort("com_desired").FixValue(context, np.r_[com, np.zeros(6)])
    controller.GetInputPort("hand_command").FixValue(context, HandCommand.idle())
    context.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(context))
    status = controller.GetOutputPort("controller_status").Eval(context)
    assert status.failure_count == 0
    return controller, controller.GetOutputPort("desired_accelerations").Eval(context).copy()


def test_a_task_added_in_one_file_and_one_config_field_acts_on_the_qp(setup):
    """tests/wbc_joint_task.py plus the field of ConfigWithJointTask: the controller builds
    the task into its stack, and the QP's elbow acceleration moves from where the other
    tasks put it to the new task's target acceleration as its weight grows."""
    plant, q0, _, _ = setup
    joint = plant.GetJointByName("left_elbow")
    q_j, v_j = joint.position_start(), joint.velocity_start()
    target = float(q0[q_j] - 0.5)
    # The free-arm task holds this (left) elbow too: off here, so the new task alone
    # pulls it.
    text = (f"{{free_arm: {{weight: 0.0}}, left_elbow_target: {{joint: left_elbow, "
            f"target_rad: {target!r}, weight: %s}}}}")
    _, baseline = _desired_accelerations(plant, q0, yaml_load_typed(
        schema=WholeBodyControllerConfig, data="{free_arm: {weight: 0.0}}"))
    a_target = 50.0 * (target - q0[q_j])  # kp (target - q), at rest
    errors = []
    for weight in (0.0, 1.0, 1e3):
        config = yaml_load_typed(schema=ConfigWithJointTask, data=text % weight)
        controller, vdot = _desired_accelerations(plant, q0, config)
        assert [task.name for task in controller.tasks][-1] == "left_elbow_target"
        errors.append(abs(vdot[v_j] - a_target))
        if weight == 0.0:  # a zero-weight row leaves the optimum where it was
            np.testing.assert_allclose(vdot, baseline, atol=1e-6)
    # Measured: |vdot_j - a_target| 25.0 (weight 0), 0.49 (1), 0.0005 (1000) rad/s^2.
    assert errors[0] > 20.0 and errors[1] < 0.1 * errors[0] and errors[2] < 1e-3 * errors[0]


def test_new_task_config_is_validated_by_the_same_loop():
    with pytest.raises(ConfigError, match=r"whole_body\.left_elbow_target\.weight=-1\.0"):
        ConfigWithJointTask(left_elbow_target=JointTargetTaskConfig(weight=-1.0)).validate()
    with pytest.raises(ConfigError, match="left_elbow_target.joint"):
        ConfigWithJointTask(left_elbow_target=JointTargetTaskConfig(joint="")).validate()


def test_every_config_field_declares_a_check():
    """validate() refuses a field without a declared check (no unchecked gain slips in)."""
    @dataclasses.dataclass
    class Unchecked(WholeBodyControllerConfig):
        extra_gain: float = 1.0

    with pytest.raises(TypeError, match="extra_gain"):
        Unchecked().validate()
    WholeBodyControllerConfig().validate()


@pytest.mark.parametrize("hand", ["right", "left"])
def test_free_arm_task_holds_the_other_arm_toward_its_nominal_angles(hand):
    from drake_handmpc.whole_body.tasks.free_arm import FreeArmTaskConfig

    plant = MultibodyPlant(0.001)
    humanoid.add_humanoid(plant)
    plant.Finalize()
    q0 = humanoid.nominal_positions(plant)
    frames = RobotFrames.from_plant(plant, CORNERS, hand)
    model = _task_model(plant, q0, frames)
    task = FreeArmTaskConfig(weight=1.0, kp=50.0, kd=14.0).build("free_arm", model)
    # The chain from the torso to the other palm is that arm's seven joints, in the
    # model's own order (shoulder first).
    expected = humanoid.LEFT_ARM_JOINTS if hand == "right" else humanoid.RIGHT_ARM_JOINTS
    assert task.joint_names == expected and task.fixed
    # a_des = kp (q0 - q) - kd v on exactly those joints, by hand.
    rng = np.random.default_rng(3)
    q, v = _random_state(plant, q0, rng)
    kin = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
    kin.q, kin.v = q, v
    stack = task_lib.TaskStack.allocate(task.num_rows, plant.num_velocities())
    task.fill(kin, None, stack, 0)
    joints = [plant.GetJointByName(name) for name in expected]
    qi = [j.position_start() for j in joints]
    vi = [j.velocity_start() for j in joints]
    np.testing.assert_allclose(stack.a_des[:7], 50.0 * (q0[qi] - q[qi]) - 14.0 * v[vi],
                               rtol=1e-12)
    J = task.constant_jacobian()
    assert np.count_nonzero(J) == 7 and np.all(J[np.arange(7), vi] == 1.0)
