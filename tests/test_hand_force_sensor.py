"""HandForceSensor against statics in tiny scenes, and its seeded noise."""

import numpy as np
import pytest
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    HalfSpace,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.hand.force_sensor import HandForceSensor

GRAVITY = 9.81
HAND_RADIUS = 0.04
FRICTION = CoulombFriction(1.0, 1.0)


def _sphere_body(plant, name, mass, radius, proximity=None):
    inertia = SpatialInertia(mass, np.zeros(3), UnitInertia.SolidSphere(radius))
    body = plant.AddRigidBody(name, inertia)
    if proximity is None:
        plant.RegisterCollisionGeometry(body, RigidTransform(), Sphere(radius), name, FRICTION)
    else:
        plant.RegisterCollisionGeometry(body, RigidTransform(), Sphere(radius), name, proximity)
    return body


def _press_scene(force_n, contact_model="point", noise_std_n=0.0, bias_n=(0, 0, 0), seed=0):
    """A hand sphere on a prismatic x-joint pushed by its actuator into a wall at x = 0.1 m.

    At rest the wall's force on the hand balances the actuator: (-force_n, 0, 0) N.
    """
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=0.001, contact_model=contact_model, discrete_contact_approximation="sap"
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    hand_props = None
    wall_props = None
    if contact_model != "point":
        hand_props = ProximityProperties()
        AddCompliantHydroelasticProperties(0.02, 1e6, hand_props)
        AddContactMaterial(dissipation=5.0, friction=FRICTION, properties=hand_props)
        wall_props = ProximityProperties()
        AddRigidHydroelasticProperties(wall_props)
        AddContactMaterial(friction=FRICTION, properties=wall_props)
    hand = _sphere_body(plant, "hand", 0.5, HAND_RADIUS, hand_props)
    joint = plant.AddJoint(
        PrismaticJoint("slide", plant.world_frame(), hand.body_frame(), [1.0, 0.0, 0.0],
                       damping=5.0)
    )
    plant.AddJointActuator("push", joint)
    X_WWall = RigidTransform([0.1 + 0.05, 0.0, 0.0])  # wall face at x = 0.1 m
    box = Box(0.1, 1.0, 1.0)
    if wall_props is None:
        plant.RegisterCollisionGeometry(plant.world_body(), X_WWall, box, "wall", FRICTION)
    else:
        plant.RegisterCollisionGeometry(plant.world_body(), X_WWall, box, "wall", wall_props)
    plant.Finalize()
    sensor = builder.AddSystem(
        HandForceSensor(plant, hand, noise_std_n=noise_std_n, bias_n=bias_n, random_seed=seed)
    )
    builder.Connect(
        plant.get_contact_results_output_port(), sensor.get_contact_results_input_port()
    )
    source = builder.AddSystem(ConstantVectorSource([force_n]))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    measured = LogVectorOutput(sensor.get_hand_force_measured_output_port(), builder, 0.001)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    # Start just touching (sphere surface at the wall face).
    joint.set_translation(plant_context, 0.1 - HAND_RADIUS)
    return diagram, plant, sensor, simulator, measured


@pytest.mark.parametrize("contact_model", ["point", "hydroelastic_with_fallback"])
def test_hand_pressed_against_wall_reads_actuator_force(contact_model):
    force_n = 30.0
    diagram, plant, sensor, simulator, _ = _press_scene(force_n, contact_model)
    simulator.AdvanceTo(1.5)
    context = sensor.GetMyContextFromRoot(simulator.get_context())
    measured = sensor.get_hand_force_measured_output_port().Eval(context)
    results = plant.get_contact_results_output_port().Eval(
        plant.GetMyContextFromRoot(simulator.get_context())
    )
    if contact_model == "point":
        assert results.num_point_pair_contacts() == 1
    else:
        assert results.num_hydroelastic_contacts() == 1
    # Statics: the hand is at rest, so wall force + actuator force = 0. 1e-3 N covers the
    # residual velocity after 1.5 s of a damped (5 N s/m) slide.
    np.testing.assert_allclose(measured, [-force_n, 0.0, 0.0], atol=1e-3)
    np.testing.assert_array_equal(
        measured, sensor.get_hand_force_true_output_port().Eval(context)
    )


def _stacked_scene(hand_first):
    """A hand sphere on the ground with a weight resting on it, both on vertical slides."""
    m_hand, m_weight, r = 0.5, 2.0, 0.05
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.001, discrete_contact_approximation="sap"), builder
    )
    plant.RegisterCollisionGeometry(
        plant.world_body(), RigidTransform(), HalfSpace(), "ground", FRICTION
    )
    # Registration order decides which body is A in each pair.
    order = [("hand", m_hand), ("weight", m_weight)]
    if not hand_first:
        order.reverse()
    bodies = {name: _sphere_body(plant, name, mass, r) for name, mass in order}
    joints = {
        name: plant.AddJoint(
            PrismaticJoint(f"{name}_z", plant.world_frame(), body.body_frame(), [0, 0, 1],
                           damping=5.0)
        )
        for name, body in bodies.items()
    }
    plant.Finalize()
    sensors = {
        name: builder.AddSystem(HandForceSensor(plant, body)) for name, body in bodies.items()
    }
    for sensor in sensors.values():
        builder.Connect(plant.get_contact_results_output_port(),
                        sensor.get_contact_results_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    joints["hand"].set_translation(plant_context, r)
    joints["weight"].set_translation(plant_context, 3 * r)
    return plant, bodies, sensors, simulator, (m_hand, m_weight)


@pytest.mark.parametrize("hand_first", [True, False])
def test_stacked_spheres_sum_every_contact_on_the_hand(hand_first):
    """The hand touches the ground and the weight; at rest the net contact force on it is
    its own weight, m_hand g up, and the weight's sensor reads m_weight g up. A sign error
    on either pair would give (m_hand + 2 m_weight) g or -m_hand g.
    """
    plant, bodies, sensors, simulator, (m_hand, m_weight) = _stacked_scene(hand_first)
    simulator.AdvanceTo(1.0)
    root = simulator.get_context()
    f_hand = sensors["hand"].get_hand_force_measured_output_port().Eval(
        sensors["hand"].GetMyContextFromRoot(root)
    )
    f_weight = sensors["weight"].get_hand_force_measured_output_port().Eval(
        sensors["weight"].GetMyContextFromRoot(root)
    )
    # 1e-3 N: residual velocity after 1 s of damped settling.
    np.testing.assert_allclose(f_hand, [0.0, 0.0, m_hand * GRAVITY], atol=1e-3)
    np.testing.assert_allclose(f_weight, [0.0, 0.0, m_weight * GRAVITY], atol=1e-3)


def test_hand_is_both_a_and_b_in_the_stacked_scenes():
    """Guards the test above: across its scenes the hand sits on both sides of a pair."""
    roles = set()
    for hand_first in (True, False):
        plant, bodies, _, simulator, _ = _stacked_scene(hand_first)
        simulator.AdvanceTo(0.01)
        results = plant.get_contact_results_output_port().Eval(
            plant.GetMyContextFromRoot(simulator.get_context())
        )
        assert results.num_point_pair_contacts() == 2
        for index in range(2):
            info = results.point_pair_contact_info(index)
            if info.bodyA_index() == bodies["hand"].index():
                roles.add("A")
            if info.bodyB_index() == bodies["hand"].index():
                roles.add("B")
    assert roles == {"A", "B"}


def _measured_log(noise_std_n, bias_n, seed, duration=0.5):
    _, _, _, simulator, log_sink = _press_scene(20.0, noise_std_n=noise_std_n, bias_n=bias_n,
                                                seed=seed)
    simulator.AdvanceTo(duration)
    log = log_sink.FindLog(simulator.get_context())
    return log.sample_times(), log.data()


def test_noise_is_seeded_and_has_the_configured_statistics():
    times, a = _measured_log(1.0, (0.5, -0.5, 2.0), seed=7)
    _, b = _measured_log(1.0, (0.5, -0.5, 2.0), seed=7)
    _, c = _measured_log(1.0, (0.5, -0.5, 2.0), seed=8)
    np.testing.assert_array_equal(a, b)  # same seed, bit-identical log
    assert np.max(np.abs(a - c)) > 0.1
    _, clean = _measured_log(0.0, (0.0, 0.0, 0.0), seed=7)
    error = a - clean  # bias + noise; the physics is unaffected by the sensor
    settled = times > 0.05
    samples = error[:, settled]
    n = samples.shape[1]
    assert n >= 400
    # Mean within 5 standard errors (1 N / sqrt(n)) of the bias; std within 15 %
    # (the standard error of a sample std is about sigma / sqrt(2 n) < 4 %).
    np.testing.assert_allclose(samples.mean(axis=1), [0.5, -0.5, 2.0], atol=5.0 / np.sqrt(n))
    np.testing.assert_allclose(samples.std(axis=1), 1.0, rtol=0.15)
    # Successive samples are independent draws (lag-1 correlation near 0).
    x = samples[0] - samples[0].mean()
    assert abs(np.dot(x[1:], x[:-1]) / np.dot(x, x)) < 0.2


def test_rejects_bad_configuration():
    _, plant, _, _, _ = _press_scene(1.0)
    hand = plant.GetBodyByName("hand")
    with pytest.raises(ConfigError, match="noise_std_n"):
        HandForceSensor(plant, hand, noise_std_n=float("nan"))
    with pytest.raises(ConfigError, match="bias_n"):
        HandForceSensor(plant, hand, bias_n=(0.0, float("inf"), 0.0))
    with pytest.raises(ConfigError, match="random_seed"):
        HandForceSensor(plant, hand, random_seed=-1)
    bare = MultibodyPlant(0.001)
    body = bare.AddRigidBody("no_geometry", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
    bare.Finalize()
    with pytest.raises(ConfigError, match="has no collision"):
        HandForceSensor(bare, body)
    with pytest.raises(ConfigError, match="finalized"):
        HandForceSensor(MultibodyPlant(0.001), body)
