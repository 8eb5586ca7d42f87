"""The whole-body controller's elbow keep-off rows (whole_body.clearance): the box distance
and its gradient against the post-run measure and finite differences, a row against the
gap's own time derivatives along a joint trajectory, the QP's room and its retry, and a
push whose recovery put the elbow in the wall without the rows."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.environment.surface import SurfaceBox
from drake_handmpc.running.stacks import elbow_clearance_points
from drake_handmpc.stations import arm_clearance as measure
from drake_handmpc.stations import humanoid
from drake_handmpc.whole_body import tasks as task_lib
from drake_handmpc.whole_body.clearance import (
    ArmClearance,
    ArmClearanceConfig,
    ClearancePoint,
)
from drake_handmpc.whole_body.config import WholeBodyControllerConfig
from drake_handmpc.whole_body.kinematics import RobotFrames, TickKinematics, compute_kinematics
from drake_handmpc.whole_body.qp import InverseDynamicsQp

CORNERS = humanoid.SOLE_CORNERS_IN_SOLE
ARM_JOINTS = ("right_shoulder_pitch", "right_shoulder_roll", "right_shoulder_yaw",
              "right_elbow")


@pytest.fixture(scope="module")
def model():
    plant = MultibodyPlant(0.001)
    humanoid.add_humanoid(plant)
    plant.Finalize()
    return plant, humanoid.nominal_positions(plant)


def _box(box):
    return np.asarray(box.R_WB), np.asarray(box.p_WB), 0.5 * np.asarray(box.size_m)


def test_the_box_distance_gradient_is_the_finite_differences_of_the_distance():
    """The rows' gradient (``box_distance_and_gradient``) against central differences of
    the distance itself (``box_signed_distance``, checked against Drake in
    tests/test_arm_clearance.py), inside and outside a tilted box."""
    rng = np.random.default_rng(11)
    box = SurfaceBox("tilted", RollPitchYaw(-0.4, 0.25, 1.1).ToRotationMatrix().matrix(),
                     np.array([0.1, -0.6, 0.9]), (0.2, 0.5, 0.7))
    R, p, half = _box(box)
    local = rng.uniform(-0.9, 0.9, size=(60, 3)) * np.asarray(box.size_m)
    points = p + local @ R.T
    distances, gradients = measure.box_distance_and_gradient(points, box)
    np.testing.assert_array_equal(distances, measure.box_signed_distance(points, box))
    np.testing.assert_allclose(np.linalg.norm(gradients, axis=1), 1.0, atol=1e-12)
    step = 1e-6
    inside = outside = 0
    for point, distance, gradient in zip(points, distances, gradients, strict=True):
        excess = np.sort(np.abs(R.T @ (point - p)) - half)
        if abs(distance) < 1e-3 or (distance < 0 and excess[2] - excess[1] < 1e-3):
            continue  # at the surface or the inside's ridge, the gradient jumps
        inside += distance < 0
        outside += distance > 0
        numeric = np.array([
            (measure.box_signed_distance(point + step * e, box)[0]
             - measure.box_signed_distance(point - step * e, box)[0]) / (2 * step)
            for e in np.eye(3)])
        np.testing.assert_allclose(gradient, numeric, atol=1e-6)
    assert inside >= 3 and outside >= 10


def _elbow_and_wall(plant, q):
    """The right elbow's world position at q and a wall box whose face is 6 cm beyond
    the elbow's link surface (toward -y), 0.5 m thick."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    point = elbow_clearance_points()[1]
    frame = plant.GetBodyByName(point.body).body_frame()
    p_W = frame.CalcPoseInWorld(context).multiply(np.asarray(point.p_BP))
    face_y = p_W[1] - point.radius_m - 0.06
    wall = SurfaceBox("wall", np.eye(3), np.array([p_W[0], face_y - 0.25, p_W[2]]),
                      (2.0, 0.5, 2.0))
    return wall, point, context


def test_a_row_is_the_barrier_on_the_gap_along_a_joint_trajectory(model):
    """Along q(t) = q + v t + a t^2 / 2 on the right arm's joints (q' = v there), the row
    C a - b must be h'' + kd h' + kp (h - min_gap) of the elbow's gap h, here by finite
    differences of the post-run measure's own distance."""
    plant, q0 = model
    q = q0.copy()
    positions = [plant.GetJointByName(name).position_start() for name in ARM_JOINTS]
    velocities = [plant.GetJointByName(name).velocity_start() for name in ARM_JOINTS]
    q[positions] += [0.3, -0.5, 0.2, -0.6]
    wall, point, context = _elbow_and_wall(plant, q)
    far = dataclasses.replace(wall, name="far", p_WB=wall.p_WB + np.array([0.0, -3.0, 0.0]))
    config = ArmClearanceConfig(kp=64.0, kd=17.0)
    clearance = ArmClearance(plant, [point], [wall, far], config,
                             plant.GetModelInstanceByName("humanoid"))
    assert clearance.max_rows == 2
    rng = np.random.default_rng(6)
    v = np.zeros(plant.num_velocities())
    a = np.zeros(plant.num_velocities())
    v[velocities] = rng.normal(0.0, 2.0, len(velocities))
    a[velocities] = rng.normal(0.0, 4.0, len(velocities))
    plant.SetVelocities(context, v)
    C = np.zeros((2, plant.num_velocities()))
    b = np.zeros(2)
    assert clearance.fill(plant, context, v, C, b) == 1  # the far box is not near

    def gap(t):
        qt = q.copy()
        qt[positions] += v[velocities] * t + 0.5 * a[velocities] * t * t
        plant.SetPositions(context, qt)
        p_W = plant.GetBodyByName(point.body).body_frame().CalcPoseInWorld(
            context).multiply(np.asarray(point.p_BP))
        return float(measure.box_signed_distance(p_W[None], wall)[0]) - point.radius_m

    dt = 1e-4
    h = gap(0.0)
    assert h == pytest.approx(0.06, abs=1e-12)
    h_dot = (gap(dt) - gap(-dt)) / (2 * dt)
    h_ddot = (gap(dt) - 2 * h + gap(-dt)) / dt ** 2
    barrier = h_ddot + config.kd * h_dot + config.kp * (h - config.min_gap_m)
    # Finite-difference error: ~dt^2 h'''' for h'', round-off ~1e-16 / dt^2 = 1e-8.
    assert float(C[0] @ a - b[0]) == pytest.approx(barrier, abs=1e-5)
    # Every term counts: the velocity, the accelerations and the velocity product Jdot v.
    plant.SetPositions(context, q)
    frame = plant.GetBodyByName(point.body).body_frame()
    p_BP = np.asarray(point.p_BP).reshape(3, 1)
    Jdv = plant.CalcBiasTranslationalAcceleration(
        context, JacobianWrtVariable.kV, frame, p_BP, plant.world_frame(),
        plant.world_frame())[:, 0]
    _, normal = measure.box_distance_and_gradient(
        frame.CalcPoseInWorld(context).multiply(p_BP)[:, 0], wall)
    normal = normal[0]
    assert abs(h_dot) > 0.1 and abs(float(C[0] @ a)) > 1.0 and abs(float(normal @ Jdv)) > 0.1


def test_rows_enter_below_the_activation_gap_only(model):
    plant, q0 = model
    wall, point, context = _elbow_and_wall(plant, q0)
    instance = plant.GetModelInstanceByName("humanoid")
    v = np.zeros(plant.num_velocities())
    C, b = np.zeros((1, v.size)), np.zeros(1)
    near = ArmClearance(plant, [point], [wall], ArmClearanceConfig(activation_gap_m=0.07),
                        instance)
    far = ArmClearance(plant, [point], [wall], ArmClearanceConfig(activation_gap_m=0.05),
                       instance)
    assert near.fill(plant, context, v, C, b) == 1
    # At rest the row asks h'' >= -kp (h - min_gap) = -100 * 0.04 (the gap's gradient
    # is +y, from the wall toward the elbow; the bias term is zero at rest).
    assert b[0] == pytest.approx(-100.0 * 0.04 - float(
        np.array([0.0, 1.0, 0.0]) @ plant.CalcBiasTranslationalAcceleration(
            context, JacobianWrtVariable.kV, plant.GetBodyByName(point.body).body_frame(),
            np.asarray(point.p_BP).reshape(3, 1), plant.world_frame(),
            plant.world_frame())[:, 0]), abs=1e-9)
    assert far.fill(plant, context, v, C, b) == 0


def test_config_rejects_an_activation_gap_within_the_margin_and_a_non_boolean_switch(model):
    with pytest.raises(ConfigError, match="activation_gap_m=0.02 must be > .*min_gap_m=0.02"):
        dataclasses.replace(WholeBodyControllerConfig(), arm_clearance=ArmClearanceConfig(
            activation_gap_m=0.02)).validate()
    with pytest.raises(ConfigError, match="arm_clearance.enabled=1 must be true or false"):
        dataclasses.replace(WholeBodyControllerConfig(), arm_clearance=ArmClearanceConfig(
            enabled=1)).validate()
    plant, _ = model
    with pytest.raises(ConfigError, match="'no_such_body'"):
        ArmClearance(plant, [ClearancePoint("no_such_body", (0, 0, 0), 0.04)], [],
                     ArmClearanceConfig(), plant.GetModelInstanceByName("humanoid"))


def _assembled(plant, q0, qp, clearance=None):
    config = WholeBodyControllerConfig().validate()
    frames = RobotFrames.from_plant(plant, CORNERS, "right")
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    plant.SetVelocities(context, np.random.default_rng(2).normal(0.0, 0.3,
                                                                 plant.num_velocities()))
    kin = TickKinematics.allocate(plant.num_positions(), plant.num_velocities())
    compute_kinematics(plant, context, frames, kin)
    model_ = task_lib.TaskModel(plant=plant, frames=frames, q_nominal=q0 + 0.2 * (
        np.arange(q0.size) >= 7), actuated_q_index=frames.actuated_q_index,
        actuated_v_index=frames.actuated_v_index,
        actuated_selection=plant.MakeActuationMatrix().T.copy())
    stack = task_lib.TaskStack.allocate(80, plant.num_velocities())
    stack.append(config.com.build("com", model_), kin, task_lib.TickReferences(
        com_desired=np.r_[kin.p_WCcm + [0.03, -0.02, 0.0], np.zeros(6)]))
    stack.append(config.posture.build("posture", model_), kin, task_lib.TickReferences())
    workspace = qp.allocate()
    qp.assemble(workspace, kin, stack, (True, True), False, np.zeros(3), 1.0, np.eye(3),
                200.0, config.stance_foot_kd, 10.0, 1e-4, 1e-5, clearance=clearance)
    return workspace


def test_the_qp_keeps_its_rows_and_solves_again_without_rows_it_cannot_meet(model):
    plant, q0 = model
    frames = RobotFrames.from_plant(plant, CORNERS, "right")
    B = plant.MakeActuationMatrix()
    nv = plant.num_velocities()
    plain = InverseDynamicsQp(B, frames.effort_limits, CORNERS, 0.7)
    roomy = InverseDynamicsQp(B, frames.effort_limits, CORNERS, 0.7, max_clearance_rows=2)
    free = plain.solve(_assembled(plant, q0, plain))
    unused = roomy.solve(_assembled(plant, q0, roomy))
    assert free.success and unused.success and not unused.clearance_dropped
    # Unbounded rows change nothing.
    np.testing.assert_allclose(unused.vdot, free.vdot, atol=1e-9)
    elbow = plant.GetJointByName("right_elbow").velocity_start()
    C = np.zeros((2, nv))
    C[0, elbow] = 1.0
    b = np.array([free.vdot[elbow] + 5.0, 0.0])
    held = roomy.solve(_assembled(plant, q0, roomy, (C, b, 1)))
    assert held.success and not held.clearance_dropped
    assert held.vdot[elbow] >= b[0] - 1e-6
    assert held.vdot[elbow] > free.vdot[elbow] + 4.9
    # vdot_elbow >= 1 and -vdot_elbow >= 1 cannot both hold: solved again without them.
    C[1, elbow] = -1.0
    dropped = roomy.solve(_assembled(plant, q0, roomy, (C, np.array([1.0, 1.0]), 2)))
    assert dropped.success and dropped.clearance_dropped
    np.testing.assert_allclose(dropped.vdot, free.vdot, atol=1e-9)
    with pytest.raises(ConfigError, match="3 clearance rows exceed the room for 2"):
        _assembled(plant, q0, roomy, (np.zeros((3, nv)), np.zeros(3), 3))


@pytest.mark.slow
def test_the_rows_keep_the_elbow_out_of_the_wall_where_the_recovery_put_it_in():
    """0 steps, phase 0.4, 150 N on the humanoid: without the rows the reaching arm's
    elbow enters the wall 0.8 s after the push (measured: 1.9 cm deep at 2.7 s), with
    them the post-run measure finds every arm link outside it."""
    from drake_handmpc.running.closed_loop import run_closed_loop
    from drake_handmpc.sweeps import push

    case = push.make_push_case(plant="humanoid", recovery_steps=0, gait_phase=0.4,
                               hand_enabled=True)
    gaps = {}
    for enabled in (False, True):
        scenario = push.case_scenario(case, 150.0)
        scenario.simulation.duration_s = 3.0
        scenario.whole_body.arm_clearance.enabled = enabled
        summary = run_closed_loop(scenario.validate())["summary"]
        gaps[enabled] = summary["arm_surface_gap_min_m"]
        assert summary["arm_clearance_dropped_ticks"] == 0
        assert (summary["arm_clearance_ticks"] > 0) == enabled
    assert gaps[False] < -0.005
    assert gaps[True] > 0.005
