"""The humanoid model: counts, mass, CoM, inertias, limits, pinned names and geometry."""

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint
from pydrake.systems.framework import DiagramBuilder

from drake_handmpc.stations import humanoid


@pytest.fixture(scope="module")
def scene():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.001)
    instance = humanoid.add_humanoid(plant, scene_graph)
    plant.Finalize()
    diagram = builder.Build()
    return diagram, plant, scene_graph, instance


def _plant_context(scene, q):
    diagram, plant, _, _ = scene
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, q)
    return context, plant_context


def test_counts(scene):
    _, plant, _, instance = scene
    assert plant.num_positions() == 38  # 7 floating base (quaternion + xyz) + 31 joints
    assert plant.num_velocities() == 37
    assert plant.num_actuators() == 31
    assert plant.num_bodies() == 33  # world + 32 links
    assert plant.GetBodyByName("pelvis").is_floating_base_body()
    revolute = [
        plant.get_joint(j) for j in plant.GetJointIndices(instance)
        if isinstance(plant.get_joint(j), RevoluteJoint)
    ]
    assert sorted(j.name() for j in revolute) == sorted(humanoid.ALL_JOINTS)
    actuated = sorted(
        plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices()
    )
    assert actuated == sorted(humanoid.ALL_JOINTS)


def test_pinned_names(scene):
    _, plant, _, instance = scene
    assert plant.GetModelInstanceName(instance) == "humanoid"
    for body in ("pelvis", "torso", "head", "left_foot", "right_foot", "left_hand", "right_hand"):
        plant.GetBodyByName(body, instance)
    for side in humanoid.SIDES:
        for frame in ("sole", "palm", "shoulder"):
            plant.GetFrameByName(f"{side}_{frame}", instance)


def test_total_mass(scene):
    _, plant, _, instance = scene
    # Sum over the links by hand, independent of CalcTotalMass.
    masses = [plant.get_body(b).default_mass() for b in plant.GetBodyIndices(instance)]
    assert sum(masses) == pytest.approx(62.5, abs=1e-6)
    context = plant.CreateDefaultContext()
    assert plant.CalcTotalMass(context) == pytest.approx(62.5, abs=1e-6)


def test_nominal_stance(scene):
    _, plant, _, _ = scene
    q0 = humanoid.nominal_positions(plant)
    assert np.all(np.isfinite(q0))
    _, context = _plant_context(scene, q0)
    p_WCcm = plant.CalcCenterOfMassPositionInWorld(context)
    # The paper's CoM height 0.78 m; 2 cm is the tolerance.
    assert abs(p_WCcm[2] - 0.78) <= 0.02
    # CoM above the support polygon (sole centres at x = 0, half foot length 0.11 m).
    assert abs(p_WCcm[0]) < 0.03 and abs(p_WCcm[1]) < 1e-9
    for side, sign in (("left", 1.0), ("right", -1.0)):
        X_WS = plant.GetFrameByName(f"{side}_sole").CalcPoseInWorld(context)
        # Feet flat: sole at z = 0 with identity orientation, to rounding (1e-12).
        np.testing.assert_allclose(X_WS.rotation().matrix(), np.eye(3), atol=1e-12)
        np.testing.assert_allclose(
            X_WS.translation(), [0.0, sign * humanoid.NOMINAL_FOOT_SEPARATION_M / 2, 0.0],
            atol=1e-12,
        )
        # Corner contact points: the sole corners lie on the ground.
        X_WF = plant.GetBodyByName(f"{side}_foot").EvalPoseInWorld(context)
        corners_W = X_WF.multiply(humanoid.SOLE_CORNERS_IN_FOOT.T).T
        np.testing.assert_allclose(corners_W[:, 2], 0.0, atol=1e-12)


def test_nominal_pose_yaw_and_offset(scene):
    _, plant, _, _ = scene
    q0 = humanoid.nominal_positions(plant, x_W=0.5, y_W=-0.2, yaw=0.3)
    _, context = _plant_context(scene, q0)
    p_L = plant.GetFrameByName("left_sole").CalcPoseInWorld(context).translation()
    p_R = plant.GetFrameByName("right_sole").CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(0.5 * (p_L + p_R), [0.5, -0.2, 0.0], atol=1e-12)
    # The left foot lies along the rotated +y axis: (-sin 0.3, cos 0.3) * 0.20 m.
    np.testing.assert_allclose(
        p_L - p_R, 0.20 * np.array([-np.sin(0.3), np.cos(0.3), 0.0]), atol=1e-12
    )


def test_every_inertia_physically_valid(scene):
    _, plant, _, instance = scene
    for index in plant.GetBodyIndices(instance):
        body = plant.get_body(index)
        M_BBo_B = body.default_spatial_inertia()
        assert M_BBo_B.IsPhysicallyValid(), body.name()
        assert body.default_mass() > 0.0, body.name()
        # Triangle inequality on the principal moments about the CoM, checked by hand.
        I_Bcm = M_BBo_B.Shift(M_BBo_B.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        moments = np.linalg.eigvalsh(I_Bcm)
        assert np.all(moments > 0.0), body.name()
        a, b, c = moments
        # 1e-12 kg m^2 slack: equality holds for thin rods, never violated beyond rounding.
        assert a + b >= c - 1e-12 and a + c >= b - 1e-12 and b + c >= a - 1e-12, body.name()


def test_joint_and_effort_limits(scene):
    _, plant, _, _ = scene
    for name in humanoid.ALL_JOINTS:
        joint = plant.GetJointByName(name)
        lower, upper = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
        assert np.isfinite(lower) and np.isfinite(upper) and lower < upper, name
        assert np.isfinite(joint.velocity_upper_limits()[0]), name
        assert joint.default_damping() == pytest.approx(0.1), name
    q0 = humanoid.nominal_positions(plant)
    assert np.all(q0[7:] >= plant.GetPositionLowerLimits()[7:])
    assert np.all(q0[7:] <= plant.GetPositionUpperLimits()[7:])
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        name = actuator.joint().name()
        effort = actuator.effort_limit()
        if name in humanoid.LEG_JOINTS:
            assert 150.0 <= effort <= 300.0, name
        elif name in humanoid.ARM_JOINTS:
            assert 40.0 <= effort <= 80.0, name
        else:
            assert 10.0 <= effort <= 200.0, name


def test_contact_geometry(scene):
    diagram, plant, scene_graph, instance = scene
    inspector = scene_graph.model_inspector()
    for side in humanoid.SIDES:
        foot = plant.GetBodyByName(f"{side}_foot")
        names = {
            inspector.GetName(g).split("::")[-1]: g
            for g in plant.GetCollisionGeometriesForBody(foot)
        }
        assert sorted(names) == [f"{side}_foot_corner_{i}" for i in range(4)]
        for i in range(4):
            X_FG = inspector.GetPoseInFrame(names[f"{side}_foot_corner_{i}"])
            # Sphere centre is one radius above the corner point.
            np.testing.assert_allclose(
                X_FG.translation(),
                humanoid.SOLE_CORNERS_IN_FOOT[i] + [0, 0, humanoid.CORNER_RADIUS_M],
                atol=1e-9,
            )
        hand = plant.GetBodyByName(f"{side}_hand")
        assert len(plant.GetCollisionGeometriesForBody(hand)) == 1
    for index in plant.GetBodyIndices(instance):
        assert len(plant.GetVisualGeometriesForBody(plant.get_body(index))) >= 1


def test_no_self_contact_when_curled(scene):
    _, plant, scene_graph, _ = scene
    # Arms swung in against the hips and a thigh raised into the pelvis: without the
    # filter these report hand-pelvis, hand-thigh and thigh-pelvis pairs (checked by hand).
    q = humanoid.nominal_positions(plant)
    context, plant_context = _plant_context(scene, q)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        plant.GetJointByName(f"{side}_shoulder_roll").set_angle(plant_context, -0.3 * sign)
        plant.GetJointByName(f"{side}_elbow").set_angle(plant_context, 0.0)
    plant.GetJointByName("left_hip_pitch").set_angle(plant_context, -1.8)
    plant.GetJointByName("left_knee").set_angle(plant_context, 0.0)
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context)
    )
    assert query.ComputePointPairPenetration() == []


def test_reach_to_the_side():
    plant = MultibodyPlant(0.0)
    humanoid.add_humanoid(plant)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, humanoid.nominal_positions(plant))
    X_WPelvis = plant.GetBodyByName("pelvis").EvalPoseInWorld(context)
    # Left arm straight out sideways: roll pi/2 about +x swings the hanging arm to +y.
    plant.GetJointByName("left_shoulder_roll").set_angle(context, np.pi / 2)
    plant.GetJointByName("left_elbow").set_angle(context, 0.0)
    p_WPalm = plant.GetFrameByName("left_palm").CalcPoseInWorld(context).translation()
    p_WShoulder = plant.GetFrameByName("left_shoulder").CalcPoseInWorld(context).translation()
    # Shoulder to palm: upper arm 0.26 + forearm 0.24 + hand offset 0.06 m.
    assert np.linalg.norm(p_WPalm - p_WShoulder) == pytest.approx(0.56, abs=1e-9)
    # The hand surface reaches a wall 0.5-0.8 m from the pelvis sideways.
    reach_y = p_WPalm[1] + humanoid.HAND_RADIUS_M - X_WPelvis.translation()[1]
    assert 0.7 <= reach_y <= 0.85


def test_sdf_is_up_to_date():
    """The committed SDF and URDF equal what the generator writes (masses stay
    consistent)."""
    import importlib.util
    import sys
    from pathlib import Path

    script = Path(humanoid.HUMANOID_SDF).with_name("make_humanoid.py")
    if not script.exists():
        pytest.skip("generator script not shipped in this install")
    spec = importlib.util.spec_from_file_location("make_humanoid", script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve annotations through sys.modules
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[spec.name]
    assert Path(humanoid.HUMANOID_SDF).read_text() == module.make_sdf()
    # The controller's URDF comes from the same description.
    assert Path(humanoid.HUMANOID_SDF).with_suffix(".urdf").read_text() == module.make_urdf()
    # Constants duplicated in humanoid.py agree with the generator.
    assert humanoid.FOOT_LENGTH_M == module.FOOT_LENGTH_M
    assert humanoid.FOOT_WIDTH_M == module.FOOT_WIDTH_M
    assert humanoid.ANKLE_HEIGHT_M == module.ANKLE_HEIGHT_M
    np.testing.assert_allclose(humanoid.SOLE_CORNERS_IN_FOOT, module.corner_offsets_in_foot())
    assert humanoid.SOLE_IN_FOOT[0] == module.FOOT_FORWARD_OFFSET_M

