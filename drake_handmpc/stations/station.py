"""Stations: the simulated world and robot as one Diagram with named ports.

A station holds what is simulated (the plant, its environment, the push, the sensors and
the monitors); controllers and planners stay outside it and are added next to it by
:mod:`drake_handmpc.running.stacks`. Two stations share the port names that mean the same thing,
so the walking stack is wired once for both.

:func:`make_humanoid_station` (the humanoid MultibodyPlant on the ground, next to the
wall of the scenario) exports:

=======================  ======  ==================================================
port                     dir     what
=======================  ======  ==================================================
``actuation``            in      joint torques (na,), N m
``robot_state``          out     plant state [q; v]
``com_state``            out     CoM position and velocity (6,), m, m/s, world
``hand_force_measured``  out     wrist sensor force ON the robot (3,), N, world
``hand_force_true``      out     the true hand contact force (3,), N, world
``hand_slip_speed``      out     largest slip speed of the hand's point contacts (1,), m/s
``hand_touches``         out     touches counted from the true hand force so far (1,)
``fall_signals``         out     pelvis height (m) and forbidden-contact code (2,)
``contact_results``      out     the plant's ContactResults
``body_poses``           out     the plant's body poses
``query_object``         out     SceneGraph's QueryObject (for renderers)
``push_force``           out     the push (3,), N, world (on the torso; on the reduced
                                 model: at the CoM)
``hand_position``        out     palm point (3,), m (hand interface only)
``shoulder_position``    out     shoulder point (3,), m (hand interface only)
=======================  ======  ==================================================

The humanoid's hand contact itself (the palm target of the planner's surface point, the
touch, the force) is the hand contact phase's, outside the station
(:func:`drake_handmpc.running.stacks.connect_hand_command`).

:func:`make_reduced_station` (the LIPM plant, :class:`~drake_handmpc.stations.lipm_plant.
LipmPlant`, with the push and, with the hand interface, a kinematic hand on a
friction-limited wall) exports the names above with the same meaning, and its own:

=======================  ======  ==================================================
port                     dir     what
=======================  ======  ==================================================
``com_desired``          in      the CoM reference (9,): position, velocity,
                                 acceleration, m, m/s, m/s^2, world (the plant follows
                                 it as a perfect whole-body controller would)
``footstep_plan``        in      a FootstepPlan: which feet are down, where the next
                                 one lands
``hand_command``         in      the hand planner's HandCommand (hand interface only)
``hand_force``           in      without the hand interface: the hand force ON the
                                 robot (3,), N, world (unconnected: zero)
``hand_point``           in      without the hand interface: where it acts (3,), m
``com_state``            out     CoM position and velocity (6,), m, m/s (z: the
                                 constant height, vertical velocity 0)
``zmp``                  out     the feet's centre of pressure (2,), m
``foot_state``           out     left foot xy, right foot xy (m), left and right on the
                                 ground (1/0) (6,)
``fallen``               out     1 once the plant's latched fall criterion held (1,)
``hand_position``        out     palm point (3,), m (hand interface only)
``shoulder_position``    out     shoulder point (3,), m (hand interface only)
``hand_contact``         out     1 when the hand holds the surface (1,) (ditto)
``hand_force``           out     the hand force the kinematic hand applies ON the robot
                                 (3,), N, world (ditto)
``slip_count``           out     the hand's update ticks on which the surface (friction
                                 or the normal-force limit) limited its force, so far
                                 (1,) (ditto)
=======================  ======  ==================================================

In a diagram of your own, ``drake_handmpc.stop_at_fall(simulator, station.diagram)``
stops the run 0.2 s after a fall on either station (``fall_signals`` or ``fallen``).

The "hand interface" (``hand_interface=True``) is what a hand planner reads and drives:
on the humanoid, the palm and shoulder points of the plant state
(:class:`~drake_handmpc.hand.palm.PalmAndShoulder`); on the reduced model, the kinematic
hand itself, with its ``hand_command`` input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_handmpc.core.config import RobotConfig
from drake_handmpc.stations.falls import MIN_JUDGED_AFTER_PUSH_S

HUMANOID_PORTS = ("actuation", "robot_state", "com_state",
                  "hand_force_measured", "hand_force_true", "hand_slip_speed", "hand_touches",
                  "fall_signals", "push_force",
                  "contact_results", "body_poses", "query_object", "hand_position",
                  "shoulder_position")
"""Every port name the humanoid station may export (see the module docstring)."""
REDUCED_PORTS = ("com_desired", "footstep_plan", "hand_command", "hand_point", "com_state", "zmp",
                 "foot_state", "fallen", "push_force", "hand_position", "shoulder_position",
                 "hand_contact", "hand_force", "slip_count")
"""Every port name the reduced station may export."""

# The humanoid hands' contact materials (the feet keep the humanoid model's point contact).
# Point contact (contact_model "point"): a compliant cover, stiffness in N/m (1 cm at
# 200 N) and SAP's dissipation time scale in s. On the 6 s demo the near-rigid default
# touched 9 times in 2 planned contacts, these values once per contact; half the
# stiffness let the hand sink off a tilted patch, 1.5 times it chattered.
HAND_POINT_CONTACT_STIFFNESS_N_PER_M = 2e4
HAND_POINT_CONTACT_RELAXATION_TIME_S = 0.03
# Hydroelastic ("hydroelastic_with_fallback"): a soft rubber-like cover, modulus in Pa,
# Hunt-Crossley dissipation in s/m, mesh resolution hint in m.
HAND_HYDROELASTIC_MODULUS_PA = 1e6
HAND_HUNT_CROSSLEY_DISSIPATION_S_PER_M = 5.0
HAND_MESH_RESOLUTION_M = 0.01


@dataclass
class HumanoidStation:
    """The humanoid station Diagram and the systems inside it (for reading contexts)."""

    diagram: object
    plant: object
    scene_graph: object
    humanoid: object  # ModelInstanceIndex
    q0: np.ndarray
    hand_force_sensor: object
    com_estimator: object
    push: object
    fall_monitor: object
    hand_kinematics: object = None  # PalmAndShoulder, with the hand interface


@dataclass
class ReducedStation:
    """The reduced station Diagram and the systems inside it."""

    diagram: object
    plant: object
    push_source: object
    hand: object = None


def add_scenario_plant(builder, scenario):
    """Adds the scenario's finalized plant (ground, surfaces, humanoid, contact materials,
    nominal default positions) with its SceneGraph to ``builder``.

    Returns ``(plant, scene_graph, humanoid_instance, q0)``.
    """
    from pydrake.multibody.plant import AddMultibodyPlant

    from drake_handmpc.environment import add_ground
    from drake_handmpc.stations import humanoid

    scenario = scenario.validate()
    sim = scenario.simulation
    plant, scene_graph = AddMultibodyPlant(sim.plant_config, builder)
    plant.set_name("plant")
    add_ground(plant, sim.ground_friction_mu)
    scenario.environment().add_to_plant(plant)
    instance = humanoid.add_humanoid(plant, scene_graph)
    _assign_robot_materials(plant, scene_graph, instance, scenario)
    plant.Finalize()
    q0 = humanoid.nominal_positions(
        plant, instance, x_W=scenario.initial_position_m[0], y_W=scenario.initial_position_m[1],
        yaw=scenario.initial_yaw_rad,
    )
    plant.SetDefaultPositions(q0)
    return plant, scene_graph, instance, q0


def _assign_robot_materials(plant, scene_graph, instance, scenario) -> None:
    """Sets the robot's contact friction so every contact has exactly the configured mu.

    Drake combines two friction coefficients as 2 a b / (a + b); giving the feet the
    ground's mu and the hands the first surface's (``Environment.hand_friction_mu``; the
    other surfaces' materials make up the difference) makes the combination that mu. The
    hands also get the compliant cover of the scenario's contact model (the
    ``HAND_*`` constants above).
    """
    from pydrake.geometry import (
        AddCompliantHydroelasticProperties,
        ProximityProperties,
        RoleAssign,
    )
    from pydrake.multibody.plant import CoulombFriction

    from drake_handmpc.stations import humanoid

    inspector = scene_graph.model_inspector()
    source_id = plant.get_source_id()
    materials = {name: scenario.simulation.ground_friction_mu for name in humanoid.FOOT_BODIES}
    hand_mu = scenario.environment().hand_friction_mu
    materials.update({name: hand_mu for name in humanoid.HAND_BODIES})
    hydroelastic = scenario.simulation.plant_config.contact_model != "point"
    for body_name, mu in materials.items():
        body = plant.GetBodyByName(body_name, instance)
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            properties = ProximityProperties(inspector.GetProximityProperties(geometry_id))
            properties.UpdateProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
            if hydroelastic and body_name in humanoid.HAND_BODIES:
                AddCompliantHydroelasticProperties(
                    HAND_MESH_RESOLUTION_M, HAND_HYDROELASTIC_MODULUS_PA, properties)
                properties.UpdateProperty("material", "hunt_crossley_dissipation",
                                          HAND_HUNT_CROSSLEY_DISSIPATION_S_PER_M)
            elif body_name in humanoid.HAND_BODIES:
                properties.UpdateProperty("material", "point_contact_stiffness",
                                          HAND_POINT_CONTACT_STIFFNESS_N_PER_M)
                properties.UpdateProperty("material", "relaxation_time",
                                          HAND_POINT_CONTACT_RELAXATION_TIME_S)
            scene_graph.AssignRole(source_id, geometry_id, properties, RoleAssign.kReplace)


def make_humanoid_station(scenario, *, hand_interface: bool = False) -> HumanoidStation:
    """The humanoid station of ``scenario`` as a built Diagram named ``station``.

    Contents: the plant (ground, surfaces, humanoid), the wrist force sensor, the CoM
    estimator, the push on the torso, the fall monitor, and with ``hand_interface`` the
    palm and shoulder points a hand planner reads. Ports: the module docstring.
    """
    from pydrake.systems.framework import DiagramBuilder

    from drake_handmpc.hand.force_sensor import HandForceSensor
    from drake_handmpc.hand.palm import PalmAndShoulder
    from drake_handmpc.stations import humanoid
    from drake_handmpc.stations.sources import ComStateEstimator, FallMonitor, PushForceSource

    scenario = scenario.validate()
    sim = scenario.simulation
    builder = DiagramBuilder()
    plant, scene_graph, instance, q0 = add_scenario_plant(builder, scenario)
    side = scenario.hand.side
    period = scenario.whole_body.control_period_s

    sensor = builder.AddNamedSystem("hand_force_sensor", HandForceSensor(
        plant, plant.GetBodyByName(f"{side}_hand", instance),
        noise_std_n=sim.hand_force_noise_std_n, bias_n=sim.hand_force_bias_n,
        random_seed=sim.random_seed, sample_period_s=period,
    ))
    builder.Connect(plant.get_contact_results_output_port(),
                    sensor.get_contact_results_input_port())

    com_estimator = builder.AddNamedSystem(
        "com_estimator", ComStateEstimator(plant, [instance]))
    builder.Connect(plant.get_state_output_port(), com_estimator.get_robot_state_input_port())

    push = builder.AddNamedSystem("push", PushForceSource.from_config(
        scenario.push, body=plant.GetBodyByName("torso", instance)))
    if scenario.push.force_n > 0.0 and scenario.push.duration_s > 0.0:
        # Unconnected when there is no push: the plant evaluates this input every step
        # (0.08 ms per call measured, ~3 % of a walking run).
        builder.Connect(push.get_spatial_forces_output_port(),
                        plant.get_applied_spatial_force_input_port())

    fall_monitor = builder.AddNamedSystem("fall_monitor", FallMonitor(
        plant, instance, plant.GetBodyByName(humanoid.BASE_BODY_NAME, instance),
        [plant.GetBodyByName(name, instance)
         for name in humanoid.FOOT_BODIES + humanoid.HAND_BODIES],
    ))
    builder.Connect(plant.get_body_poses_output_port(), fall_monitor.get_body_poses_input_port())
    builder.Connect(plant.get_contact_results_output_port(),
                    fall_monitor.get_contact_results_input_port())

    builder.ExportInput(plant.get_actuation_input_port(), "actuation")
    exports = {
        "robot_state": plant.get_state_output_port(),
        "com_state": com_estimator.get_com_state_output_port(),
        "hand_force_measured": sensor.get_hand_force_measured_output_port(),
        "hand_force_true": sensor.get_hand_force_true_output_port(),
        "hand_slip_speed": sensor.get_hand_slip_speed_output_port(),
        "hand_touches": sensor.get_hand_touches_output_port(),
        "fall_signals": fall_monitor.get_fall_signals_output_port(),
        "contact_results": plant.get_contact_results_output_port(),
        "body_poses": plant.get_body_poses_output_port(),
        "query_object": scene_graph.get_query_output_port(),
        "push_force": push.get_push_force_output_port(),
    }

    kinematics = None
    if hand_interface:
        kinematics = builder.AddNamedSystem("hand_kinematics", PalmAndShoulder(
            plant, plant.GetFrameByName(f"{side}_palm", instance),
            plant.GetFrameByName(f"{side}_shoulder", instance)))
        builder.Connect(plant.get_state_output_port(), kinematics.get_robot_state_input_port())
        for name in ("hand_position", "shoulder_position"):
            exports[name] = kinematics.GetOutputPort(name)
    for name, port in exports.items():
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name("station")
    return HumanoidStation(
        diagram=diagram, plant=plant, scene_graph=scene_graph, humanoid=instance, q0=q0,
        hand_force_sensor=sensor, com_estimator=com_estimator, push=push,
        fall_monitor=fall_monitor, hand_kinematics=kinematics)


SHOULDER_OFFSET_W = (0.0, 0.18, 0.45)
"""Left shoulder relative to the CoM, world frame, m (the humanoid's nominal stance)."""
REDUCED_HAND_DROP_M = 0.55
"""The reduced hand starts this far below the shoulder, m (the arm hanging down)."""


@dataclass
class ReducedHandConfig:
    """The reduced model's kinematic hand (the hand interface of the reduced station)."""

    # Hand speed toward its target, m/s, and how long the hand stays at its chosen
    # point before the touch, s (the contact planner's reach-time model).
    hand_speed: float
    reach_delay: float
    # Largest shoulder-to-hand distance, m.
    arm_length: float = 0.75
    # Time constant of the applied force following the commanded one, s (0: perfect).
    force_time_constant: float = 0.02


def reduced_shoulder_offset(scenario) -> np.ndarray:
    """(3,) the reduced hand's shoulder relative to the CoM, world, m: ``SHOULDER_OFFSET_W``
    on the side of ``scenario.hand.side``."""
    side = 1.0 if scenario.hand.side == "left" else -1.0
    return np.array(SHOULDER_OFFSET_W) * np.array([1.0, side, 1.0])


MIN_RUN_AFTER_PUSH_S = {"humanoid": MIN_JUDGED_AFTER_PUSH_S, "lipm": 0.0}
"""How long a pushed run must go on after the push ends for its station's fall verdict,
by ``scenario.plant``, in seconds. The humanoid's fall is read from the pelvis height
and the forbidden contacts, which lag the push (``falls.MIN_JUDGED_AFTER_PUSH_S``: without
the hand the default demo falls 0.96 s after its push ends); the reduced plant's
criterion is on the capture point and latches when it holds, so any run length gives its
verdict (0: no requirement, a run may even end before its push does)."""


def min_run_after_push_s(plant: str) -> float:
    """``MIN_RUN_AFTER_PUSH_S`` of the station ``plant`` ("humanoid" or "lipm"), s."""
    from drake_handmpc.core.errors import ConfigError

    if plant not in MIN_RUN_AFTER_PUSH_S:
        raise ConfigError(f"plant={plant!r} must be one of {sorted(MIN_RUN_AFTER_PUSH_S)}")
    return MIN_RUN_AFTER_PUSH_S[plant]


def make_station(scenario, **options):
    """The station of ``scenario.plant``: :func:`make_humanoid_station` ("humanoid") or
    :func:`make_reduced_station` ("lipm"), with ``options`` passed on."""
    scenario = scenario.validate()
    if scenario.plant == "lipm":
        return make_reduced_station(scenario, **options)
    return make_humanoid_station(scenario, **options)


def make_reduced_station(scenario, initial_footholds=None, *, robot=None) -> ReducedStation:
    """The reduced station of a scenario with ``plant: lipm``, as a built Diagram named
    ``station``.

    From the scenario: the robot (``robot`` when given: the LIPM model the caller
    resolved, e.g. from the humanoid plant), the push (the humanoid station's source), the
    surfaces' body half-planes (the CoM keep-out of the plant's fall), and with
    ``task: demo`` the kinematic hand (``contact_planner.hand_speed``, ``reach_delay`` and
    ``arm_length``),
    its shoulder on the side of ``hand.side``.

    Args:
        scenario: the Scenario.
        initial_footholds: Footholds at t = 0 (the walking planner's); None: the
            scenario's walking planner's.
        robot: the RobotConfig to use instead of ``scenario.robot``.

    Ports: the module docstring.
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Adder, ConstantVectorSource, MatrixGain

    from drake_handmpc.hand.reduced_hand import ReducedHand
    from drake_handmpc.stations.lipm_plant import LipmPlant
    from drake_handmpc.stations.sources import PushForceSource

    robot = robot or scenario.robot
    if initial_footholds is None:
        initial_footholds = walking_planner(scenario, robot).planner.initial_footholds()
    mpc_period_s = scenario.mpc.period_s
    body_half_planes = scenario.environment().body_half_planes()
    hand = None
    if scenario.task == "demo":
        hand = ReducedHandConfig(hand_speed=scenario.contact_planner.hand_speed,
                                 reach_delay=scenario.contact_planner.reach_delay,
                                 arm_length=scenario.contact_planner.arm_length)
    shoulder_offset_W = reduced_shoulder_offset(scenario)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("lipm_plant", LipmPlant(
        robot=robot,
        initial_footholds=np.vstack([initial_footholds.left_xy, initial_footholds.right_xy]),
        initial_com_xy=0.5 * (initial_footholds.left_xy + initial_footholds.right_xy),
        update_period_s=mpc_period_s / 10.0,
        body_half_planes=body_half_planes,
    ))
    push_source = builder.AddNamedSystem("push", PushForceSource.from_config(scenario.push))
    builder.Connect(push_source.get_push_force_output_port(), plant.get_push_force_input_port())
    builder.ExportInput(plant.get_com_desired_input_port(), "com_desired")
    builder.ExportInput(plant.get_footstep_plan_input_port(), "footstep_plan")
    exports = {
        "com_state": plant.get_com_state_output_port(),
        "zmp": plant.get_zmp_output_port(),
        "foot_state": plant.get_foot_state_output_port(),
        "fallen": plant.get_fallen_output_port(),
        "push_force": push_source.get_push_force_output_port(),
    }
    hand_system = None
    if hand is None:
        builder.ExportInput(plant.get_hand_force_input_port(), "hand_force")
        builder.ExportInput(plant.get_hand_point_input_port(), "hand_point")
    else:
        # Shoulder = CoM position + a constant offset.
        select = np.hstack([np.eye(3), np.zeros((3, 3))])
        com_position = builder.AddSystem(MatrixGain(select))
        offset = builder.AddSystem(ConstantVectorSource(np.asarray(shoulder_offset_W, dtype=float)))
        shoulder = builder.AddNamedSystem("shoulder", Adder(2, 3))
        builder.Connect(plant.get_com_state_output_port(), com_position.get_input_port())
        builder.Connect(com_position.get_output_port(), shoulder.get_input_port(0))
        builder.Connect(offset.get_output_port(), shoulder.get_input_port(1))
        initial_hand = (np.array([0.0, 0.0, robot.com_height_m])
                        + np.asarray(shoulder_offset_W, dtype=float)
                        + np.array([0.0, 0.0, -REDUCED_HAND_DROP_M]))
        hand_system = builder.AddNamedSystem("hand", ReducedHand(
            initial_hand, hand_speed=hand.hand_speed, reach_delay=hand.reach_delay,
            arm_length=hand.arm_length,
            force_time_constant=hand.force_time_constant))
        builder.Connect(shoulder.get_output_port(), hand_system.get_shoulder_position_input_port())
        builder.Connect(hand_system.get_hand_force_output_port(), plant.get_hand_force_input_port())
        builder.Connect(hand_system.get_hand_position_output_port(),
                        plant.get_hand_point_input_port())
        builder.ExportInput(hand_system.get_hand_command_input_port(), "hand_command")
        exports.update({
            "shoulder_position": shoulder.get_output_port(),
            "hand_position": hand_system.get_hand_position_output_port(),
            "hand_contact": hand_system.get_hand_contact_output_port(),
            "hand_force": hand_system.get_hand_force_output_port(),
            "slip_count": hand_system.get_slip_count_output_port(),
        })
    for name, port in exports.items():
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name("station")
    return ReducedStation(diagram=diagram, plant=plant, push_source=push_source,
                          hand=hand_system)


def walking_planner(scenario, robot: RobotConfig | None = None, *, initial_footholds=None,
                    initial_com_xy=None):
    """The Stage-1 planner system of a scenario, for either plant (not added to any
    builder): its ``mpc`` config, the surfaces' footstep half-planes (``foot_clearance_m``)
    and CoM keep-out half-planes (``body_clearance_m``), the commanded velocity.

    Args:
        scenario: the Scenario.
        robot: the RobotConfig to use instead of ``scenario.robot``.
        initial_footholds: Footholds at t = 0; None: the planner's nominal stance.
        initial_com_xy: the CoM at t = 0 (m); None: the planner's default.
    """
    from drake_handmpc.walking.system import WalkingMpcSystem

    environment = scenario.environment()
    return WalkingMpcSystem.from_config(
        robot=robot or scenario.robot, gait=scenario.gait, mpc=scenario.mpc,
        no_step_half_planes=environment.no_step_half_planes(),
        initial_footholds=initial_footholds,
        reference_velocity_xy=np.asarray(scenario.walk_velocity_mps, dtype=float),
        initial_com_xy=initial_com_xy,
        body_half_planes=environment.body_half_planes())
