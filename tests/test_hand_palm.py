"""The palm against a surface (drake_handmpc.hand.palm): the palm goal and the gap against
the humanoid's own hand sphere, the touch on constructed signals, and the palm and
shoulder points against the plant's forward kinematics."""

import numpy as np
import pytest

from drake_handmpc.hand.palm import PalmAndShoulder, is_touch, palm_goal, surface_gap


@pytest.fixture(scope="module")
def humanoid():
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from drake_handmpc.stations import humanoid

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    instance = humanoid.add_humanoid(plant, scene_graph)
    plant.Finalize()
    q = humanoid.nominal_positions(plant, instance)
    # Bend the right arm so the palm is not where the nominal stance puts it.
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    plant.GetJointByName("right_elbow", instance).set_angle(context, -1.1)
    plant.GetJointByName("right_shoulder_pitch", instance).set_angle(context, -0.4)
    return plant, scene_graph, instance, context


def _hand_sphere(plant, scene_graph, instance, context):
    """The right hand's collision sphere: its centre (world, m) and radius (m), read from
    SceneGraph (not from the package's constants)."""
    from pydrake.geometry import Sphere

    inspector = scene_graph.model_inspector()
    body = plant.GetBodyByName("right_hand", instance)
    (geometry,) = plant.GetCollisionGeometriesForBody(body)
    shape = inspector.GetShape(geometry)
    assert isinstance(shape, Sphere)
    X_WB = plant.EvalBodyPoseInWorld(context, body)
    return (X_WB @ inspector.GetPoseInFrame(geometry)).translation(), shape.radius()


def test_the_palm_goal_of_a_touching_surface_point_is_the_hand_sphere_centre(humanoid):
    from drake_handmpc.stations.humanoid import HAND_RADIUS_M

    plant, scene_graph, instance, context = humanoid
    centre, radius = _hand_sphere(plant, scene_graph, instance, context)
    assert radius == pytest.approx(HAND_RADIUS_M)
    palm = plant.GetFrameByName("right_palm", instance).CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(palm, centre, atol=1e-12)
    for normal in (np.array([0.0, 1.0, 0.0]), np.array([0.6, 0.0, 0.8])):
        # The plane that touches the sphere, its point below the centre along -n.
        touching = centre - radius * normal
        np.testing.assert_allclose(palm_goal(touching, normal, HAND_RADIUS_M, 0.0), palm,
                                   atol=1e-12)
        assert surface_gap(palm, touching, normal, HAND_RADIUS_M) == pytest.approx(0.0, abs=1e-12)
        # A press depth moves the goal into the surface; the gap is signed.
        np.testing.assert_allclose(palm_goal(touching, normal, HAND_RADIUS_M, 0.01),
                                   palm - 0.01 * normal, atol=1e-12)
        assert surface_gap(palm, touching + 0.05 * normal, normal,
                           HAND_RADIUS_M) == pytest.approx(-0.05)
        assert surface_gap(palm, touching - 0.02 * normal, normal,
                           HAND_RADIUS_M) == pytest.approx(0.02)


def test_a_touch_needs_the_force_and_the_palm_at_the_surface():
    # A constructed force ramp and a palm that reaches the surface at sample 6.
    force = np.array([0.0, 0.5, 1.0, 1.9, 2.0, 2.5, 3.0, 3.0, 1.0])
    gap = np.array([0.10, 0.08, 0.06, 0.04, 0.03, 0.021, 0.02, -0.005, -0.005])
    touched = [is_touch(f, g, 2.0, 0.02) for f, g in zip(force, gap, strict=True)]
    # Force alone (samples 4, 5: bias in free air) is not a touch; both at once are,
    # the thresholds inclusive; the force falling away ends it.
    assert touched == [False, False, False, False, False, False, True, True, False]


def test_palm_and_shoulder_points_are_the_frames_in_world(humanoid):
    plant, _, instance, context = humanoid
    system = PalmAndShoulder(plant, plant.GetFrameByName("right_palm", instance),
                             plant.GetFrameByName("right_shoulder", instance))
    system_context = system.CreateDefaultContext()
    system.get_robot_state_input_port().FixValue(
        system_context, plant.GetPositionsAndVelocities(context))
    for port, frame in (("hand_position", "right_palm"),
                        ("shoulder_position", "right_shoulder")):
        expected = plant.GetFrameByName(frame, instance).CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(system.GetOutputPort(port).Eval(system_context), expected,
                                   atol=1e-12)
    bad = plant.GetPositionsAndVelocities(context).copy()
    bad[0] = np.nan
    system.get_robot_state_input_port().FixValue(system_context, bad)
    np.testing.assert_array_equal(system.GetOutputPort("hand_position").Eval(system_context),
                                  np.zeros(3))
