"""Whole-body inverse-dynamics controller: QP physics, cones, fallbacks, closed loop."""

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.geometry import HalfSpace
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.hand.command import HandCommand
from drake_handmpc.stations import humanoid
from drake_handmpc.walking.plan import Footstep, FootstepPlan
from drake_handmpc.whole_body import support
from drake_handmpc.whole_body import tasks as task_lib
from drake_handmpc.whole_body.config import WholeBodyControllerConfig
from drake_handmpc.whole_body.controller import HandMode, WholeBodyController
from drake_handmpc.whole_body.kinematics import RobotFrames, TickKinematics, compute_kinematics
from drake_handmpc.whole_body.qp import InverseDynamicsQp, sole_wrench_map
from drake_handmpc.whole_body.status import TickOutcome

CORNERS = humanoid.SOLE_CORNERS_IN_SOLE


@pytest.fixture(scope="module")
def model():
    plant = MultibodyPlant(0.001)
    humanoid.add_humanoid(plant)
    plant.Finalize()
    q0 = humanoid.nominal_positions(plant)
    return plant, q0


def _random_state(plant, q0, rng, joint_sigma=0.05, velocity_sigma=0.2):
    q = q0.copy()
    q[7:] += rng.normal(0.0, joint_sigma, q.size - 7)
    quaternion = np.array([1.0, 0.0, 0.0, 0.0]) + rng.normal(0.0, 0.03, 4)
    q[:4] = quaternion / np.linalg.norm(quaternion)
    q[4:7] += rng.normal(0.0, 0.02, 3)
    v = rng.normal(0.0, velocity_sigma, plant.num_velocities())
    return q, v


def _task_model(plant, q0, frames):
    """What the controller hands its tasks at construction."""
    B = plant.MakeActuationMatrix()
    return task_lib.TaskModel(plant=plant, frames=frames, q_nominal=q0,
                              actuated_q_index=frames.actuated_q_index,
                              actuated_v_index=frames.actuated_v_index,
                              actuated_selection=B.T.copy())


def _append(stack, group, name, model, kin, com_desired=None, **refs):
    """Builds the task of config ``group`` and appends its rows for this state."""
    references = task_lib.TickReferences(**refs)
    if com_desired is not None:
        references.com_desired = com_desired
    stack.append(group.build(name, model), kin, references)


def _assemble_and_solve(plant, q0, q, v, stance, hand_in_qp, config, f_desired=None,
                        R_WC=None, known_hand_force=None):
    f_desired = np.zeros(3) if f_desired is None else f_desired
    R_WC = np.eye(3) if R_WC is None else R_WC
    frames = RobotFrames.from_plant(plant, CORNERS, "right")
    B = plant.MakeActuationMatrix()
    qp = InverseDynamicsQp(B, frames.effort_limits, CORNERS, config.foot_friction_mu,
                           config.hand_friction_mu)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    kin = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
    compute_kinematics(plant, context, frames, kin)
    stack = task_lib.TaskStack.allocate(80, plant.num_velocities())
    com_desired = np.r_[kin.p_WCcm + [0.01, -0.01, 0.0], np.zeros(6)]
    model = _task_model(plant, q0, frames)
    _append(stack, config.com, "com", model, kin, com_desired)
    _append(stack, task_lib.PelvisTaskConfig(weight=10.0, kp=100.0, kd=20.0), "pelvis",
            model, kin)
    _append(stack, config.posture, "posture", model, kin)
    buffers = qp.allocate()
    qp.assemble(buffers, kin, stack, stance, hand_in_qp, f_desired, 1.0, R_WC, 200.0,
                config.stance_foot_kd, 10.0, 1e-4, 1e-5, known_hand_force=known_hand_force)
    return qp, qp.solve(buffers), context, kin, frames


@pytest.mark.parametrize("seed", range(9))
def test_qp_solution_satisfies_equations_of_motion_and_cones(model, seed):
    """Seeds 0-2: no hand force; 3-5: the hand force a QP variable ("in_qp"); 6-8: a
    known hand force in the equations of motion (the "feedback" mode's
    ``feedback_force_in_dynamics``), which Drake's inverse dynamics must see applied at
    the palm beside the QP's foot forces."""
    plant, q0 = model
    rng = np.random.default_rng(seed)
    config = WholeBodyControllerConfig().validate()
    q, v = _random_state(plant, q0, rng)
    stance = [(True, True), (True, False), (False, True)][seed % 3]
    hand_in_qp = 3 <= seed < 6
    known = np.array([-60.0, 15.0, 25.0]) if seed >= 6 else None
    # A wall in front: normal -x (toward the robot), the desired force pushes the robot back.
    R_WC = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    f_desired = np.array([-20.0, 0.0, 0.0])
    qp, solution, context, kin, frames = _assemble_and_solve(
        plant, q0, q, v, stance, hand_in_qp, config, f_desired, R_WC, known
    )
    assert solution.success, solution.exitflag

    # Independent check: Drake's inverse dynamics with the corner forces applied through
    # corner-point Jacobians (not the QP's wrench map), gravity and damping included.
    world = plant.world_frame()
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(context, forces)
    corner_forces = qp.foot_forces(solution, kin.R_WS)
    external = np.zeros(plant.num_velocities())
    for foot, name in enumerate(("left_sole", "right_sole")):
        frame = plant.GetFrameByName(name)
        for k in range(4):
            J = plant.CalcJacobianTranslationalVelocity(
                context, JacobianWrtVariable.kV, frame, CORNERS[k], world, world
            )
            external += J.T @ corner_forces[foot, k]
    palm = plant.GetFrameByName("right_palm")
    J_palm = plant.CalcJacobianTranslationalVelocity(
        context, JacobianWrtVariable.kV, palm, np.zeros(3), world, world
    )
    external += J_palm.T @ (solution.f_hand if known is None else known)
    forces.mutable_generalized_forces()[:] += external
    tau_id = plant.CalcInverseDynamics(context, solution.vdot, forces)
    B = plant.MakeActuationMatrix()
    # Base rows are daqp equalities (tolerance ~1e-9 of N-scale entries) and actuated
    # rows are recovered exactly; 1e-6 N (N m) leaves room for round-off on ~600 N.
    np.testing.assert_allclose(tau_id, B @ solution.tau, atol=1e-6)

    mu = config.foot_friction_mu
    for foot in range(2):
        local = corner_forces[foot] @ kin.R_WS[foot]  # rows: forces in the sole frame
        if stance[foot]:
            # Pyramid |f_x|, |f_y| <= mu f_z, f_z >= 0; 1e-7 N of solver tolerance.
            assert np.all(local[:, 2] >= -1e-7)
            assert np.all(np.abs(local[:, :2]) <= mu * local[:, 2:3] + 1e-7)
            # Stance sole: J vdot + Jdot v = -kd V (6 rows), daqp equality tolerance.
            achieved = kin.J_feet[foot] @ solution.vdot + kin.Jdv_feet[foot]
            np.testing.assert_allclose(achieved, -config.stance_foot_kd * kin.V_WS[foot],
                                       atol=1e-6)
        else:
            np.testing.assert_allclose(local, 0.0, atol=1e-9)
    if hand_in_qp:
        f_local = R_WC.T @ solution.f_hand
        assert f_local[2] >= -1e-7
        assert np.all(np.abs(f_local[:2]) <= config.hand_friction_mu * f_local[2] + 1e-7)
    else:
        np.testing.assert_allclose(solution.f_hand, 0.0, atol=1e-9)
    assert np.all(np.abs(solution.tau) <= frames.effort_limits + 1e-6)


def test_sole_wrench_map_matches_cross_products():
    rng = np.random.default_rng(3)
    mu = 0.6
    G = sole_wrench_map(CORNERS, mu)
    lam = rng.uniform(0.0, 10.0, 16)
    edges = np.array([[mu, mu, 1.0], [mu, -mu, 1.0], [-mu, mu, 1.0], [-mu, -mu, 1.0]]).T
    forces = [edges @ lam[4 * k: 4 * k + 4] for k in range(4)]
    torque = sum(np.cross(CORNERS[k], forces[k]) for k in range(4))
    # Exact arithmetic on O(10) numbers: 1e-12.
    np.testing.assert_allclose(G @ lam, np.r_[torque, sum(forces)], atol=1e-12)


def test_swing_trajectory_endpoints_apex_and_derivatives():
    trajectory = task_lib.SwingTrajectory(
        p_start=np.array([0.0, 0.1, 0.0]), p_end=np.array([0.2, 0.1, 0.0]),
        yaw_start=0.0, yaw_end=0.1, t_start=1.0, t_end=2.0, apex_height=0.05,
    )
    p0, v0, a0, *_ = trajectory.evaluate(1.0)
    p1, v1, a1, yaw1, *_ = trajectory.evaluate(2.0)
    pm, *_ = trajectory.evaluate(1.5)
    np.testing.assert_allclose(p0, [0.0, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(p1, [0.2, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.r_[v0, a0, v1, a1], 0.0, atol=1e-12)
    # Mid-swing: half the way, at the apex (64 (1/2)^6 = 1).
    np.testing.assert_allclose(pm, [0.1, 0.1, 0.05], atol=1e-12)
    assert yaw1 == pytest.approx(0.1)
    # Velocity and acceleration against central differences (h = 1e-5 s: error ~h^2 * p''').
    h = 1e-5
    for t in (1.2, 1.5, 1.9):
        p_plus, v_plus, *_ = trajectory.evaluate(t + h)
        p_minus, v_minus, *_ = trajectory.evaluate(t - h)
        _, v, a, *_ = trajectory.evaluate(t)
        np.testing.assert_allclose((p_plus - p_minus) / (2 * h), v, atol=1e-6)
        np.testing.assert_allclose((v_plus - v_minus) / (2 * h), a, atol=1e-5)


def test_rotation_error_recovers_axis_angle():
    rng = np.random.default_rng(5)
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RotationMatrix

    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0.0, 3.0)
        R = RotationMatrix(AngleAxis(rng.uniform(0, 1), axis)).matrix()
        R_ref = RotationMatrix(AngleAxis(angle, axis)).matrix() @ R
        # arccos near the chosen angles is well conditioned: 1e-9 rad.
        np.testing.assert_allclose(task_lib.rotation_error(R_ref, R), angle * axis, atol=1e-9)


def test_config_rejects_bad_values():
    with pytest.raises(ConfigError, match=r"whole_body\.com\.kp=nan"):
        WholeBodyControllerConfig(com=task_lib.ComTaskConfig(kp=float("nan"))).validate()
    with pytest.raises(ConfigError, match=r"whole_body\.swing_foot\.apex_height_m=-0\.1"):
        WholeBodyControllerConfig(
            swing_foot=task_lib.SwingFootTaskConfig(apex_height_m=-0.1)).validate()
    with pytest.raises(ConfigError, match="control_period_s=0.5"):
        WholeBodyControllerConfig(control_period_s=0.5).validate()
    with pytest.raises(ConfigError, match="fallback_hold_ticks=1.5"):
        WholeBodyControllerConfig(fallback_hold_ticks=1.5).validate()
    with pytest.raises(ConfigError, match="hand_force_mode"):
        WholeBodyControllerConfig(hand_force_mode="magic").validate()
    with pytest.raises(ConfigError, match="torque_limit_scale"):
        WholeBodyControllerConfig(torque_limit_scale=0.0).validate()


def test_controller_rejects_bad_construction(model):
    plant, q0 = model
    with pytest.raises(ConfigError, match="q_nominal"):
        WholeBodyController(plant, WholeBodyControllerConfig(), q0[:-1], CORNERS, hand="right")
    bad = q0.copy()
    bad[10] = np.nan
    with pytest.raises(ConfigError, match="q_nominal"):
        WholeBodyController(plant, WholeBodyControllerConfig(), bad, CORNERS, hand="right")
    with pytest.raises(ConfigError, match="sole_corners_S"):
        WholeBodyController(plant, WholeBodyControllerConfig(), q0, CORNERS[:3], hand="right")


def _tick_once(controller, plant, q, v, com_desired, hand_mode=HandMode.IDLE,
               f_desired=(0.0, 0.0, 0.0), f_measured=(0.0, 0.0, 0.0), candidate=None):
    context = controller.CreateDefaultContext()
    controller.GetInputPort("robot_state").FixValue(context, np.r_[q, v])
    controller.GetInputPort("com_desired").FixValue(context, com_desired)
    controller.GetInputPort("hand_command").FixValue(context, HandCommand(
        mode=HandMode(hand_mode), target_W=np.array([0.3, -0.2, 1.0]),
        force_desired_W=np.array(f_desired, dtype=float), candidate=candidate))
    controller.GetInputPort("hand_force_measured").FixValue(context, f_measured)
    update = controller.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(update)
    return context


def test_controller_output_is_finite_on_random_states(model):
    plant, q0 = model
    rng = np.random.default_rng(11)
    for mode in ("feedback", "in_qp"):
        config = WholeBodyControllerConfig(hand_force_mode=mode)
        controller = WholeBodyController(plant, config, q0, CORNERS, hand="right")
        for trial in range(8):
            # Far from nominal on purpose: large joint noise and velocities.
            q, v = _random_state(plant, q0, rng, joint_sigma=0.5, velocity_sigma=2.0)
            com = rng.normal(0.0, 0.3, 9)
            hand_mode = HandMode(trial % 4)
            context = _tick_once(controller, plant, q, v, com, hand_mode,
                                 f_desired=[-30.0, 0.0, 0.0], f_measured=[-25.0, 1.0, 0.0])
            u = controller.GetOutputPort("actuation").Eval(context)
            assert u.shape == (plant.num_actuators(),)
            assert np.all(np.isfinite(u))
            assert np.all(np.abs(u) <= controller.torque_limits + 1e-9)
            status = controller.GetOutputPort("controller_status").Eval(context)
            assert status.solve_count == 1
            assert status.first_failure_time_s is None


def test_non_finite_input_takes_the_counted_fallback(model):
    plant, q0 = model
    controller = WholeBodyController(plant, WholeBodyControllerConfig(), q0, CORNERS, hand="right")
    com = np.full(9, np.nan)
    context = _tick_once(controller, plant, q0, np.zeros(plant.num_velocities()), com)
    status = controller.GetOutputPort("controller_status").Eval(context)
    assert status.failure_count == 1
    assert status.outcome == TickOutcome.GRAVITY_COMPENSATION  # no previous solution
    assert np.all(np.isfinite(controller.GetOutputPort("actuation").Eval(context)))


def test_infeasible_qp_is_reported_as_failure(model):
    plant, q0 = model
    config = WholeBodyControllerConfig()
    qp, solution, *_ = _assemble_and_solve(plant, q0, q0, np.zeros(plant.num_velocities()),
                                           (True, True), False, config)
    assert solution.success
    # Impossible torque limits: every actuator's lower bound above its upper bound.
    frames = RobotFrames.from_plant(plant, CORNERS, "right")
    impossible = InverseDynamicsQp(plant.MakeActuationMatrix(), frames.effort_limits, CORNERS,
                                   config.foot_friction_mu)
    workspace = impossible.allocate()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    kin = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
    compute_kinematics(plant, context, frames, kin)
    stack = task_lib.TaskStack.allocate(80, plant.num_velocities())
    _append(stack, config.com, "com", _task_model(plant, q0, frames), kin,
            np.r_[kin.p_WCcm, np.zeros(6)])
    impossible.assemble(workspace, kin, stack, (True, True), False, np.zeros(3), 1.0,
                        np.eye(3), 200.0, 10.0, 10.0, 1e-4, 1e-5)
    buffers = workspace.layouts[workspace.active]
    n = buffers.H.shape[0]
    rows = slice(n + buffers.torque_row_start, n + buffers.num_rows)
    buffers.lower[rows] = buffers.upper[rows] + 1.0
    failed = impossible.solve(workspace)
    assert not failed.success
    assert failed.exitflag != 1
    assert np.all(np.isfinite(failed.tau))


def test_failed_solves_hold_previous_then_gravity_compensation(model):
    plant, q0 = model
    # Impossible torque limits: every corner must push >= 200 N (1600 N in all, more than
    # the 613 N weight, so the robot must accelerate upward), through legs allowed 1e-3
    # of their effort limits. daqp reports the QP infeasible on every tick.
    config = WholeBodyControllerConfig(torque_limit_scale=1e-3, min_corner_normal_force_n=200.0,
                                       fallback_hold_ticks=2)
    controller = WholeBodyController(plant, config, q0, CORNERS, hand="right")
    context = controller.CreateDefaultContext()
    v = np.zeros(plant.num_velocities())
    controller.GetInputPort("robot_state").FixValue(context, np.r_[q0, v])
    com = np.r_[[-0.003, 0.0, 0.78], np.zeros(6)]
    controller.GetInputPort("com_desired").FixValue(context, com)
    outcomes = []
    # Seed the "previous solution" as if one solve had succeeded.
    previous = np.linspace(-0.01, 0.01, plant.num_actuators())  # within the 1e-3 limits
    controller.set_last_good_actuation(context, previous)
    actuations = []
    for k in range(4):
        context.SetTime(0.003 + 0.001 * k)
        context.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(context))
        status = controller.GetOutputPort("controller_status").Eval(context)
        outcomes.append(TickOutcome(status.outcome))
        actuations.append(controller.GetOutputPort("actuation").Eval(context).copy())
        assert np.all(np.isfinite(actuations[-1]))
    assert status.solve_count == 4
    assert status.failure_count == 4
    assert status.qp_exitflag != 1
    assert outcomes == [TickOutcome.HOLD_PREVIOUS, TickOutcome.HOLD_PREVIOUS,
                        TickOutcome.GRAVITY_COMPENSATION, TickOutcome.GRAVITY_COMPENSATION]
    assert status.gravity_fallback_count == 2
    assert status.first_failure_time_s == pytest.approx(0.003)  # the first tick's time
    np.testing.assert_array_equal(actuations[0], previous)
    # Gravity compensation at rest: u = -B^T tau_g(q0) (the plant's), clipped to limits.
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q0)
    expected = -plant.MakeActuationMatrix().T @ plant.CalcGravityGeneralizedForces(plant_context)
    limits = controller.torque_limits
    np.testing.assert_allclose(actuations[3], np.clip(expected, -limits, limits), atol=1e-9)


def _closed_loop(config, duration_s, plan_system=None, com_source=None):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    humanoid.add_humanoid(plant, scene_graph)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(),
                                    "ground", CoulombFriction(1.0, 1.0))
    plant.Finalize()
    q0 = humanoid.nominal_positions(plant)
    controller = builder.AddSystem(WholeBodyController(plant, config, q0, CORNERS, hand="right"))
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    com0 = plant.CalcCenterOfMassPositionInWorld(context)
    if com_source is None:
        com_source = builder.AddSystem(ConstantVectorSource(np.r_[com0, np.zeros(6)]))
    else:
        com_source = builder.AddSystem(com_source)
    builder.Connect(plant.get_state_output_port(), controller.GetInputPort("robot_state"))
    builder.Connect(com_source.get_output_port(0), controller.GetInputPort("com_desired"))
    if plan_system is not None:
        builder.AddSystem(plan_system)
        builder.Connect(plan_system.get_output_port(0), controller.GetInputPort("footstep_plan"))
    builder.Connect(controller.GetOutputPort("actuation"), plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), q0)
    simulator.AdvanceTo(duration_s)
    plant_context = plant.GetMyContextFromRoot(root)
    status = controller.GetOutputPort("controller_status").Eval(
        controller.GetMyContextFromRoot(root)
    )
    feet = [plant.GetFrameByName(f"{s}_sole").CalcPoseInWorld(plant_context).translation()
            for s in ("left", "right")]
    return plant.CalcCenterOfMassPositionInWorld(plant_context), com0, status, feet


def test_short_stand_stays_up():
    com, com0, status, _ = _closed_loop(WholeBodyControllerConfig(), 1.0)
    assert status.failure_count == 0
    assert status.solve_count == 1000  # 1 s at 1 kHz, first tick at t = 0... t = 0.999
    # Standing still: the CoM stays within 1 cm of where it started (falling moves it
    # by tens of cm).
    np.testing.assert_allclose(com, com0, atol=0.01)


class _StepInPlace(LeafSystem):
    """A fixed stepping schedule for the test: right foot swings at [0.3, 0.8] s."""

    def __init__(self, right_xy):
        super().__init__()
        self._right_xy = np.asarray(right_xy, dtype=float)
        self.DeclareAbstractOutputPort(
            "footstep_plan", lambda: AbstractValue.Make(None), self._calc,
            prerequisites_of_calc={self.time_ticket()},
        )

    def _calc(self, context, output):
        t = context.get_time()
        step = Footstep(position_xy=self._right_xy, side="right", liftoff_time_s=0.3,
                        touchdown_time_s=0.8)
        output.set_value(FootstepPlan(
            time_s=t, stance_side="left", stance_position_xy=-self._right_xy,
            swing_side="right", swing_start_xy=self._right_xy,
            in_double_support=not (0.3 <= t < 0.8), next_footstep=step,
            liftoff_time_s=0.3, touchdown_time_s=0.8, gait_phase=0.0,
        ))


class _ShiftOverLeftFoot(LeafSystem):
    """CoM reference: a smooth shift over the left sole by 0.2 s, back after 0.9 s."""

    def __init__(self, com0, left_y):
        super().__init__()
        self._com0 = np.asarray(com0, dtype=float)
        self._left_y = float(left_y)
        self.DeclareVectorOutputPort("com_desired", 9, self._calc,
                                     prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context, output):
        t = context.get_time()
        s = _smooth(t / 0.25) - _smooth((t - 0.9) / 0.25)
        com = self._com0.copy()
        com[1] += s * (self._left_y - 0.015)
        output.SetFromVector(np.r_[com, np.zeros(6)])


def _smooth(u):
    u = min(max(u, 0.0), 1.0)
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def test_short_step_in_place_stays_up_and_lands_on_target():
    plant = MultibodyPlant(0.001)
    humanoid.add_humanoid(plant)
    plant.Finalize()
    q0 = humanoid.nominal_positions(plant)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    com0 = plant.CalcCenterOfMassPositionInWorld(context)
    right = plant.GetFrameByName("right_sole").CalcPoseInWorld(context).translation()
    left = plant.GetFrameByName("left_sole").CalcPoseInWorld(context).translation()
    target = right[:2] + [0.05, 0.0]  # a 5 cm step forward
    config = WholeBodyControllerConfig(com=task_lib.ComTaskConfig(kp=60.0))
    com, _, status, feet = _closed_loop(
        config, 1.2, plan_system=_StepInPlace(target),
        com_source=_ShiftOverLeftFoot(com0, left[1]),
    )
    assert status.failure_count == 0
    # Stayed up: the CoM height is within 3 cm of nominal (a fall drops it by > 0.3 m).
    assert abs(com[2] - com0[2]) < 0.03
    # The right sole landed within 2 cm of the commanded foothold (the bar).
    np.testing.assert_allclose(feet[1][:2], target, atol=0.02)
    assert abs(feet[1][2]) < 0.01


def test_centroidal_shortcut_matches_drake_com_and_gravity(model):
    plant, q0 = model
    frames = RobotFrames.from_plant(plant, CORNERS)
    assert frames.centroidal_shortcut
    general = dataclasses.replace(frames, centroidal_shortcut=False)
    rng = np.random.default_rng(21)
    context = plant.CreateDefaultContext()
    fast = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
    slow = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
    for _ in range(5):
        q, v = _random_state(plant, q0, rng, joint_sigma=0.4, velocity_sigma=1.5)
        compute_kinematics(plant, context, frames, fast, q, v)
        compute_kinematics(plant, context, general, slow, q, v)
        # Exact identities evaluated two ways: round-off only (1e-9 of O(1..600) values).
        for name in ("J_com", "Jdv_com", "tau_g", "bias", "J_pelvis", "Jdv_pelvis", "w_WP"):
            np.testing.assert_allclose(getattr(fast, name), getattr(slow, name), atol=1e-9,
                                       err_msg=name)
        # And against Drake's own gravity forces directly.
        plant.SetPositions(context, q)
        np.testing.assert_allclose(fast.tau_g, plant.CalcGravityGeneralizedForces(context),
                                   atol=1e-9)


def test_short_walk_in_place_through_the_scenario_diagram():
    """The shipped walk_in_place scenario (Stage-1 MPC -> controller -> plant) for one
    step: the right foot lifts off near 1.0 s and lands at 2.0 s."""
    from drake_handmpc.running.simulation import simulate
    from drake_handmpc.scenarios.scenario import load_scenario

    scenario = load_scenario(None, "walk_in_place", "{simulation: {duration_s: 2.3}}")
    log = simulate(scenario)
    assert not log.fell, log.error
    assert log.qp_failures == 0
    # The swing foot rose (apex 6 cm by default) and came down again.
    assert log.sole_positions[:, 1, 2].max() > 0.03
    assert abs(log.sole_positions[-1, 1, 2]) < 0.005
    # Landed within the 2 cm of the footstep the MPC commanded for it
    # (``footstep`` columns 0-1: next footstep, column 2: its touchdown time).
    before = np.flatnonzero((np.abs(log.footstep[:, 2] - 2.0) < 1e-6)
                            & (log.times_s < 2.0))
    assert before.size > 0
    target = log.footstep[before[-1], :2]
    np.testing.assert_allclose(log.sole_positions[-1, 1, :2], target, atol=0.02)
    # CoM tracking of the plan: RMS within the 2 cm.
    error = log.com[:, :2] - log.com_desired[:, :2]
    assert np.sqrt(np.mean(np.sum(error**2, axis=1))) < 0.02


def _palm_velocities(plant, q0, seed, count=6):
    """(v, palm velocity) for ``count`` random joint velocities v at ``q0`` (base still),
    the palm's by central finite differences of its position (O(h^2) = 1e-12 m/s), the
    ones under 0.05 m/s left out (too small to test a power against)."""
    context = plant.CreateDefaultContext()
    palm = plant.GetFrameByName("right_palm")

    def palm_at(q):
        plant.SetPositions(context, q)
        return palm.CalcPoseInWorld(context).translation()

    rng = np.random.default_rng(seed)
    pairs = []
    for _ in range(count):
        v = np.zeros(plant.num_velocities())
        v[6:] = rng.normal(size=plant.num_velocities() - 6)  # joints only, base still
        plant.SetPositions(context, q0)
        qdot = plant.MapVelocityToQDot(context, v)
        h = 1e-6
        palm_velocity = (palm_at(q0 + h * qdot) - palm_at(q0 - h * qdot)) / (2 * h)
        if np.linalg.norm(palm_velocity) >= 0.05:
            pairs.append((v, palm_velocity))
    return pairs


def test_hand_force_feedback_pushes_harder_when_the_measured_force_is_low(model):
    """The physical effect of the hand-force law, by virtual work on finite-difference palm
    motion (no Jacobian of the controller's): a torque change tau = B du acts on the robot
    like a force F at the palm when tau . v = F . (dp/dt) for every joint velocity v.

    f is the force ON the robot: the wall pushes the hand toward +y with f_d = 20 N.
    - Measured 5 N instead of 35 N (below the desired): the extra torque must press the
      palm harder into the wall, F = -P (35 - 5) N along y with P = 0.7: -21 N.
    - Entering contact (same QP: hand_position contact_kp = kp) adds the whole
      F = -(f_d + P (f_d - f_m)): the robot pushes the wall with the commanded force.
    Fails if the feedback sign is flipped (the hand would back off when the force is too
    low), the term is dropped or scaled, or it acts through another point than the palm."""
    plant, q0 = model
    config = WholeBodyControllerConfig(
        hand_position=task_lib.HandPositionTaskConfig(contact_kp=150.0, kp=150.0),
        force_feedback_gain=0.7)
    controller = WholeBodyController(plant, config, q0, CORNERS, hand="right")
    v0 = np.zeros(plant.num_velocities())
    com = np.r_[[-0.003, 0.0, 0.78], np.zeros(6)]
    f_desired = np.array([0.0, 20.0, 0.0])

    def actuation(mode, f_measured):
        context = _tick_once(controller, plant, q0, v0, com, mode, f_desired, f_measured)
        return controller.GetOutputPort("actuation").Eval(context).copy()

    low = actuation(HandMode.IN_CONTACT, [0.0, 5.0, 0.0])
    high = actuation(HandMode.IN_CONTACT, [0.0, 35.0, 0.0])
    measured = np.array([1.0, 15.0, -2.0])
    touching = actuation(HandMode.IN_CONTACT, measured)
    reaching = actuation(HandMode.REACHING, measured)

    B = plant.MakeActuationMatrix()  # actuator torques -> generalized forces
    pairs = _palm_velocities(plant, q0, seed=4)
    assert len(pairs) >= 4
    for v, palm_velocity in pairs:
        # Both sides are powers of O(10 W); the QPs agree to daqp's 1e-8 and the finite
        # difference to ~1e-8 m/s: 1e-6 W.
        assert (B @ (low - high)) @ v == pytest.approx(
            np.array([0.0, -0.7 * 30.0, 0.0]) @ palm_velocity, abs=1e-6)
        commanded = f_desired + 0.7 * (f_desired - measured)
        assert (B @ (touching - reaching)) @ v == pytest.approx(
            -commanded @ palm_velocity, abs=1e-6)


def test_the_feedback_cone_fraction_limits_the_commanded_force_along_the_surface(model):
    """With ``feedback_cone_fraction`` the commanded force's part along the surface is
    scaled to at most that fraction of the candidate's mu times the measured normal force,
    its normal part kept (virtual work on finite-difference palm motion, as above): here
    the command f_d + P (f_d - f_m) has 27 N along the normal (+y) and 26.9 N along the
    surface, the measured normal force is 10 N, mu 1 and the fraction 0.8, so 8 N are left
    along the surface. Without a candidate (no surface known) it is not limited."""
    from drake_handmpc.core.contacts import ContactCandidate

    plant, q0 = model
    candidate = ContactCandidate.from_normal(np.array([0.3, -0.2, 1.0]),
                                             np.array([0.0, 1.0, 0.0]), 1.0, 400.0, "wall")
    v0 = np.zeros(plant.num_velocities())
    com = np.r_[[-0.003, 0.0, 0.78], np.zeros(6)]
    f_desired, f_measured = np.array([0.0, 20.0, 15.0]), np.array([1.0, 10.0, -2.0])

    def actuation(fraction, mode, with_candidate=True):
        config = WholeBodyControllerConfig(
            hand_position=task_lib.HandPositionTaskConfig(contact_kp=150.0, kp=150.0),
            force_feedback_gain=0.7, feedback_cone_fraction=fraction)
        controller = WholeBodyController(plant, config, q0, CORNERS, hand="right")
        context = _tick_once(controller, plant, q0, v0, com, mode, f_desired, f_measured,
                             candidate if with_candidate else None)
        return controller.GetOutputPort("actuation").Eval(context).copy()

    limited = actuation(0.8, HandMode.IN_CONTACT)
    free = actuation(0.0, HandMode.IN_CONTACT)
    no_surface = actuation(0.8, HandMode.IN_CONTACT, with_candidate=False)
    reaching = actuation(0.8, HandMode.REACHING)
    command = f_desired + 0.7 * (f_desired - f_measured)  # [-0.7, 27, 26.9]
    along = command - command[1] * np.array([0.0, 1.0, 0.0])
    expected = np.array([0.0, command[1], 0.0]) + 8.0 / np.linalg.norm(along) * along

    B = plant.MakeActuationMatrix()
    pairs = _palm_velocities(plant, q0, seed=5)
    assert len(pairs) >= 4
    for v, palm_velocity in pairs:
        assert (B @ (limited - reaching)) @ v == pytest.approx(
            -expected @ palm_velocity, abs=1e-6)
        assert (B @ (free - reaching)) @ v == pytest.approx(-command @ palm_velocity, abs=1e-6)
        assert (B @ (no_surface - reaching)) @ v == pytest.approx(
            -command @ palm_velocity, abs=1e-6)


def test_the_qp_plans_with_the_measured_hand_force_within_the_cone_and_limit(model):
    """``feedback_force_in_dynamics``: "measured" puts the measured force, its normal part
    clipped to the candidate's limit and its part along the surface to mu times that, into
    the QP's equations of motion; "desired" puts the desired force there. Here the
    measured force has 60 N along the normal (+y) against a 40 N limit and 30.4 N along
    the surface against mu 0.5: the QP must plan what "desired" plans for the force
    written out below, 40 N normal and 20 N along the surface. "none" plans another
    motion (the hand's push is then missing from the plan)."""
    from drake_handmpc.core.contacts import ContactCandidate

    plant, q0 = model
    candidate = ContactCandidate.from_normal(np.array([0.3, -0.2, 1.0]),
                                             np.array([0.0, 1.0, 0.0]), 0.5, 40.0, "wall")
    v0 = np.zeros(plant.num_velocities())
    com = np.r_[[-0.003, 0.0, 0.78], np.zeros(6)]
    measured = np.array([30.0, 60.0, 5.0])
    along = np.array([30.0, 0.0, 5.0])
    expected = np.array([0.0, 40.0, 0.0]) + 20.0 / np.linalg.norm(along) * along

    def accelerations(mode, f_desired, f_measured):
        config = WholeBodyControllerConfig(feedback_force_in_dynamics=mode)
        controller = WholeBodyController(plant, config, q0, CORNERS, hand="right")
        context = _tick_once(controller, plant, q0, v0, com, HandMode.IN_CONTACT,
                             f_desired, f_measured, candidate)
        assert controller.GetOutputPort("controller_status").Eval(context).failure_count == 0
        return controller.GetOutputPort("desired_accelerations").Eval(context).copy()

    from_measured = accelerations("measured", [0.0, 20.0, 0.0], measured)
    from_desired = accelerations("desired", expected, [0.0, 3.0, 0.0])
    without = accelerations("none", [0.0, 20.0, 0.0], measured)
    np.testing.assert_allclose(from_measured, from_desired, atol=1e-8)
    assert np.max(np.abs(without - from_measured)) > 1e-3  # measured: 3.7e-3


def test_support_phase_from_footstep_plan():
    step = Footstep(position_xy=np.array([0.1, -0.1]), side="right", liftoff_time_s=1.0,
                    touchdown_time_s=2.0)
    plan = FootstepPlan(time_s=1.5, stance_side="left", stance_position_xy=np.zeros(2),
                        swing_side="right", swing_start_xy=np.array([0.0, -0.1]),
                        in_double_support=False, next_footstep=step, liftoff_time_s=1.0,
                        touchdown_time_s=2.0, gait_phase=0.5)
    phase = support.support_phase_from_plan(plan)
    assert phase.stance == (True, False)
    assert phase.swing_foot == support.RIGHT
    np.testing.assert_array_equal(phase.touchdown_xy, [0.1, -0.1])
    assert support.support_phase_from_plan(None) == support.DOUBLE_SUPPORT
    assert support.support_phase_from_plan(
        dataclasses.replace(plan, in_double_support=True)).stance == (True, True)
    # A malformed swing interval falls back to double support, the safe choice.
    assert support.support_phase_from_plan(
        dataclasses.replace(plan, touchdown_time_s=0.5)).stance == (True, True)


def test_config_loads_from_yaml_and_validates():
    from pydrake.common.yaml import yaml_load_typed

    config = yaml_load_typed(
        schema=WholeBodyControllerConfig,
        data="{com: {kp: 50.0}, hand_force_mode: in_qp, swing_foot: {apex_height_m: 0.08}}",
    ).validate()
    assert config.com.kp == 50.0
    assert config.com.kd == 20.0  # the rest of a group keeps its defaults
    assert config.hand_force_mode == "in_qp"
    assert config.swing_foot.apex_height_m == 0.08
    assert config.control_period_s == 0.001  # untouched fields keep their defaults
    loaded = yaml_load_typed(schema=WholeBodyControllerConfig, data="{foot_friction_mu: -1.0}")
    with pytest.raises(ConfigError, match="foot_friction_mu=-1.0"):
        loaded.validate()


def _tick_problem(plant, q0, frames, config, qp, rng, stack):
    """Kinematics of a random state and a CoM + posture task stack assembled into qp."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    plant.SetVelocities(context, rng.normal(0.0, 0.5, plant.num_velocities()))
    kin = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
    compute_kinematics(plant, context, frames, kin)
    model = _task_model(plant, q0 + 0.3 * (np.arange(q0.size) >= 7), frames)
    _append(stack, config.com, "com", model, kin,
            np.r_[kin.p_WCcm + [0.05, -0.05, 0.02], np.zeros(6)])
    if stack.fixed_rows == 0:
        _append(stack, config.posture, "posture", model, kin)
    workspace = qp.allocate()
    qp.assemble(workspace, kin, stack, (True, False), False, np.zeros(3), 1.0, np.eye(3),
                200.0, config.stance_foot_kd, 10.0, 1e-4, 1e-5)
    return kin, workspace


@pytest.mark.parametrize("limit_scale", [10.0, 0.3])
def test_torque_rows_left_out_or_added_match_the_full_qp(model, limit_scale):
    """The solve leaves the torque-limit rows out first and writes them only when that
    solution violates them; either way the result is the full QP's optimum, here
    recomputed by daqp on the complete problem with B^T D built independently."""
    import daqp

    plant, q0 = model
    config = WholeBodyControllerConfig().validate()
    frames = RobotFrames.from_plant(plant, CORNERS, "right")
    B = plant.MakeActuationMatrix()
    limits = limit_scale * frames.effort_limits
    qp = InverseDynamicsQp(B, limits, CORNERS, config.foot_friction_mu)
    stack = task_lib.TaskStack.allocate(80, plant.num_velocities())
    _, workspace = _tick_problem(plant, q0, frames, config, qp, np.random.default_rng(3),
                                 stack)
    solution = qp.solve(workspace)
    assert solution.success
    buffers = workspace.layouts[workspace.active]
    # Measured on this state: 0.3 x the effort limits binds (|tau| reaches the limit),
    # 10 x does not (the rows are then never written).
    assert buffers.torque_rows_written == (limit_scale < 1.0)

    n = buffers.H.shape[0]
    start = buffers.torque_row_start
    A = buffers.A.copy()
    A[start:] = B.T @ buffers.dynamics  # the torque rows as a product with B itself
    Bb = B.T @ buffers.bias
    upper, lower = buffers.upper.copy(), buffers.lower.copy()
    upper[n + start:] = limits - Bb
    lower[n + start:] = -limits - Bb
    x, _, exitflag, _ = daqp.solve(buffers.H, buffers.f, A, upper, lower, buffers.sense)
    assert exitflag == 1
    # Both are daqp optima of the same strictly convex QP: agreement to solver tolerance
    # (primal ~1e-6 on accelerations of order 1-100).
    np.testing.assert_allclose(solution.vdot, x[:plant.num_velocities()], atol=1e-5)
    np.testing.assert_allclose(solution.tau, B.T @ (buffers.dynamics @ x + buffers.bias),
                               atol=1e-4)
    assert np.all(np.abs(solution.tau) <= limits + 1e-6)


def test_fixed_task_rows_give_the_same_qp_as_rows_added_every_tick(model):
    """The stack caches the Gram of the fixed tasks (posture, the free arm, and the pelvis
    with the centroidal shortcut); the assembled cost must equal the one of a stack that treats
    every task as varying and re-adds all rows each tick (the plain path)."""
    plant, q0 = model
    config = WholeBodyControllerConfig().validate()
    frames = RobotFrames.from_plant(plant, CORNERS, "right")
    B = plant.MakeActuationMatrix()
    qp = InverseDynamicsQp(B, frames.effort_limits, CORNERS, config.foot_friction_mu)
    nv = plant.num_velocities()
    model_ = _task_model(plant, q0, frames)
    tasks = [group.build(name, model_) for name, group in config.task_groups()]
    tasks.sort(key=lambda task: not task.fixed)
    assert [task.name for task in tasks if task.fixed] == ["posture", "free_arm", "pelvis"]
    q, v = _random_state(plant, q0, np.random.default_rng(5))
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    kin = TickKinematics.allocate(plant.num_positions(), nv)
    compute_kinematics(plant, context, frames, kin)
    refs = task_lib.TickReferences(
        com_desired=np.r_[kin.p_WCcm + [0.05, -0.05, 0.02], np.zeros(6)],
        R_heading=task_lib.yaw_rotation(0.1), hand_tracking=True,
        hand_target=kin.p_WH + [0.1, 0.0, 0.05])
    workspaces = []
    for fixed_gram in (False, True):
        stack = task_lib.TaskStack.for_tasks(tasks, nv, fixed_gram=fixed_gram)
        # Posture: one row per actuator; the free arm: its 7 joints; the pelvis: 3.
        assert stack.fixed_rows == (B.shape[1] + 7 + 3 if fixed_gram else 0)
        stack.fill(kin, refs)
        workspace = qp.allocate()
        qp.assemble(workspace, kin, stack, (True, True), False, np.zeros(3), 1.0, np.eye(3),
                    200.0, config.stance_foot_kd, 10.0, 1e-4, 1e-5)
        workspaces.append(workspace.layouts[workspace.active])
    a, b = workspaces
    # Same sums in a different order: round-off of entries up to ~2000 (CoM weight).
    np.testing.assert_allclose(a.H, b.H, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.f, b.f, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.A[:a.torque_row_start], b.A[:b.torque_row_start])
