"""The arm-to-surface clearance (stations.arm_clearance) against Drake's own signed-distance
queries: a box against small spheres, the arm links as Drake capsules against the wall."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pydrake.geometry import Box, Capsule, CollisionFilterDeclaration, ProximityProperties, Sphere
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.environment.surface import SurfaceBox
from drake_handmpc.scenarios.scenario import load_scenario
from drake_handmpc.stations import arm_clearance as ac
from drake_handmpc.stations.humanoid import HUMANOID_SDF, kinematics_plant, nominal_positions


def _drake_distances(boxes, moving_shapes, poses):
    """Drake's signed distance of each moving shape (at its pose) to the nearest box."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    for k, box in enumerate(boxes):
        plant.RegisterCollisionGeometry(
            plant.world_body(), RigidTransform(RotationMatrix(box.R_WB), box.p_WB),
            Box(*box.size_m), f"box{k}", ProximityProperties())
    bodies = []
    for k, shape in enumerate(moving_shapes):
        body = plant.AddRigidBody(f"moving{k}", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
        plant.RegisterCollisionGeometry(body, RigidTransform(), shape, f"shape{k}",
                                        ProximityProperties())
        bodies.append(body)
    plant.Finalize()
    # Only shape-to-box pairs: the links' capsules overlap at the elbow.
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(plant.CollectRegisteredGeometries(bodies)))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    for body, pose in zip(bodies, poses, strict=True):
        plant.SetFreeBodyPose(plant_context, body, pose)
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context))
    inspector = query.inspector()
    nearest = {}
    for pair in query.ComputeSignedDistancePairwiseClosestPoints():
        names = {inspector.GetName(pair.id_A), inspector.GetName(pair.id_B)}
        shape = next((n for n in names if "shape" in n), None)
        if shape is None or all("shape" in n for n in names):
            continue
        key = int(shape.split("shape")[-1])
        nearest[key] = min(nearest.get(key, np.inf), pair.distance)
    return np.array([nearest[k] for k in range(len(moving_shapes))])


def test_box_signed_distance_matches_drake_inside_and_outside():
    rng = np.random.default_rng(7)
    box = SurfaceBox("tilted", RollPitchYaw(0.3, -0.2, 0.9).ToRotationMatrix().matrix(),
                     np.array([0.2, -0.1, 0.8]), (0.1, 0.6, 0.4))
    # Uniform in the box's frame over 1.6 times its size: about a quarter inside.
    local = rng.uniform(-0.8, 0.8, size=(40, 3)) * np.asarray(box.size_m)
    points = box.p_WB + local @ box.R_WB.T
    radius = 1e-3
    expected = _drake_distances([box], [Sphere(radius)] * len(points),
                                [RigidTransform(p) for p in points]) + radius
    got = ac.box_signed_distance(points, box)
    assert np.sum(got < 0) >= 3 and np.sum(got > 0) >= 3  # both sides were tested
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_arm_links_match_the_model():
    """ARM_LINKS's segments and radii are the SDF's visual cylinders (spanning the link
    from its joint down its z axis)."""
    root = ET.parse(HUMANOID_SDF).getroot()
    for body, end_B, radius in ac.ARM_LINKS:
        visual = root.find(f".//link[@name='{body}']/visual")
        pose = [float(v) for v in visual.find("pose").text.split()]
        cylinder = visual.find("geometry/cylinder")
        length = float(cylinder.find("length").text)
        assert float(cylinder.find("radius").text) == radius
        assert end_B == (0.0, 0.0, -length)
        assert pose[:3] == [0.0, 0.0, pytest.approx(-length / 2)]


def test_arm_gaps_match_drake_capsules_at_the_wall():
    """The humanoid beside the demo's wall, shifted toward it and with seeded random arm
    joints: the smallest link-to-wall gap equals Drake's capsule-to-box signed distance."""
    scenario = load_scenario()
    boxes = scenario.environment().visual_boxes()
    plant, context, _ = kinematics_plant()
    rng = np.random.default_rng(3)
    arm_joints = [f"right_{j}" for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw",
                                          "elbow")]
    got, expected = [], []
    for target in np.linspace(-0.03, 0.03, 7):
        plant.SetPositions(context, nominal_positions(plant))
        for name in arm_joints:
            joint = plant.GetJointByName(name)
            joint.set_angle(context, rng.uniform(joint.position_lower_limits()[0],
                                                 joint.position_upper_limits()[0]))
        # Slide the robot toward the wall (its face normal is +y) until the gap is near
        # the target: the wall's broad face is then the nearest feature.
        arms = plant.GetPositions(context).copy()
        gap = ac.arm_surface_gaps(arms[None, :], boxes)[0]
        y_index = plant.GetPositionNames(add_model_instance_prefix=False).index("pelvis_y")
        arms[y_index] -= gap - target
        got.append(ac.arm_surface_gaps(arms[None, :], boxes)[0])
        plant.SetPositions(context, arms)  # the call above left the context at these
        shapes, poses = [], []
        for name, end_B, radius in ac.ARM_LINKS:
            X_WB = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(name))
            shapes.append(Capsule(radius, -end_B[2]))
            poses.append(X_WB.multiply(RigidTransform([0.0, 0.0, end_B[2] / 2])))
        expected.append(np.min(_drake_distances(boxes, shapes, poses)))
    got, expected = np.array(got), np.array(expected)
    assert np.sum(got < 0) >= 3 and np.sum(got > 0) >= 3  # in and out of the wall
    np.testing.assert_allclose(got, np.linspace(-0.03, 0.03, 7), atol=1e-9)
    # A capsule against the wall's broad face is exact at its segment's ends, so the
    # sampled links and Drake's capsules agree: to rounding when apart, to 1e-7 when
    # penetrating (Drake finds a capsule's penetration into a box iteratively).
    np.testing.assert_allclose(got[got >= 0], expected[got >= 0], atol=1e-9)
    np.testing.assert_allclose(got, expected, atol=1e-6)


def test_arm_gaps_refuse_positions_of_another_robot():
    with pytest.raises(ConfigError, match="does not hold the humanoid's"):
        ac.arm_surface_gaps(np.zeros((1, 3)), [])


def test_humanoid_nominal_stance_keeps_clear_and_no_box_is_infinite():
    plant, _, _ = kinematics_plant()
    q = nominal_positions(plant)[None, :]
    assert ac.arm_surface_gaps(q, [])[0] == np.inf
    # The demo's wall at 0.45 m: the nominal stance's right arm is well clear of it.
    gap = ac.arm_surface_gaps(q, load_scenario().environment().visual_boxes())[0]
    assert 0.1 < gap < 0.45
