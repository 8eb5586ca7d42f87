"""Stacks: the controllers and planners added next to a station, by port name.

:func:`add_walking_stack` adds the Stage-1 walking MPC and, optionally, the Stage-2 hand
contact planner to a builder that holds a station (:mod:`drake_handmpc.stations.station`). It is
written once for both stations: it reads ``com_state`` from the station and, with the
hand, ``hand_position``, ``shoulder_position`` and (on the reduced station)
``hand_contact``, and drives the reduced station's ``hand_command``. When the station
takes ``com_desired`` and ``footstep_plan`` itself (the reduced station) the MPC drives
them; on the humanoid the whole-body controller takes them instead
(:func:`add_whole_body_controller`, :func:`connect_reference`).

:func:`connect_hand_command` is the one place where a hand planner's command reaches
the whole-body controller (the contact planner's and the reach task's alike).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.hand.config import HandConfig


@dataclass
class HandStack:
    """What the hand planner of a walking stack needs: the candidates, the planning
    (``ContactPlannerConfig``) and the hand (its planner system's tick, rest point and
    release)."""

    candidates: list
    planner: object  # ContactPlannerConfig
    config: HandConfig = field(default_factory=HandConfig)
    enabled: bool = True
    # Where the planner learns that the hand touches: the station's ``hand_contact``
    # port (True), or the caller connects it (the humanoid's hand contact phase does).
    contact_from_station: bool = True


@dataclass
class WalkingStack:
    """The systems :func:`add_walking_stack` added."""

    walking_mpc: object
    hand_planner: object = None
    command_vectors: object = None
    reach_delay_source: object = None
    # True when the planner's ``hand_contact`` input is left for the caller.
    hand_contact_free: bool = False


def add_walking_stack(builder, station, walking_mpc, *, robot, mpc,
                      hand: HandStack | None = None,
                      reach_delay_steps: int | None = 0) -> WalkingStack:
    """Adds the walking MPC (and the hand planner) next to ``station``.

    Args:
        builder: the DiagramBuilder that holds ``station`` (a station Diagram).
        station: the station system in ``builder``.
        walking_mpc: the (not yet added) WalkingMpcSystem, started from the station's feet.
        robot, mpc: RobotConfig (the planner's mass) and the MPC config (T, N).
        hand: the hand planner; None: no planner.
        reach_delay_steps: without a hand, a constant N_D drives the MPC; None leaves
            its ``reach_delay_steps`` input free for the caller.
    """
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_handmpc.hand.command_vectors import HandCommandVectors
    from drake_handmpc.hand.planner_system import HandContactPlannerSystem

    walking_mpc = builder.AddNamedSystem("walking_mpc", walking_mpc)
    builder.Connect(station.GetOutputPort("com_state"), walking_mpc.GetInputPort("com_state"))
    for name in ("com_desired", "footstep_plan"):
        if station.HasInputPort(name):
            builder.Connect(walking_mpc.GetOutputPort(name), station.GetInputPort(name))
    stack = WalkingStack(walking_mpc=walking_mpc)
    if hand is None:
        if reach_delay_steps is not None:
            delay = int(reach_delay_steps)
            if delay != reach_delay_steps or not 0 <= delay < mpc.horizon_steps:
                raise ConfigError(
                    f"reach_delay_steps={reach_delay_steps!r} must be an integer in "
                    f"[0, mpc.horizon_steps={mpc.horizon_steps})")
            stack.reach_delay_source = builder.AddNamedSystem(
                "reach_delay_steps", ConstantVectorSource([float(delay)]))
            builder.Connect(stack.reach_delay_source.get_output_port(),
                            walking_mpc.GetInputPort("reach_delay_steps"))
        return stack
    config = hand.config.validate()
    planner = builder.AddNamedSystem("hand_planner", HandContactPlannerSystem(
        hand.candidates, hand.planner, robot, mpc_period_s=mpc.period_s,
        horizon_steps=mpc.horizon_steps, period_s=config.period_s,
        rest_offset_W=config.rest_offset_m, release_time_s=config.release_time_s,
        release_hold_s=config.release_hold_s,
        enabled=hand.enabled))
    builder.Connect(walking_mpc.GetOutputPort("walking_plan"),
                    planner.GetInputPort("walking_plan"))
    inputs = ("com_state", "hand_position", "shoulder_position") + (
        ("hand_contact",) if hand.contact_from_station else ())
    for name in inputs:
        builder.Connect(station.GetOutputPort(name), planner.GetInputPort(name))
    if station.HasInputPort("hand_command"):  # the reduced station's kinematic hand
        builder.Connect(planner.GetOutputPort("hand_command"),
                        station.GetInputPort("hand_command"))
    builder.Connect(planner.GetOutputPort("reach_delay_steps"),
                    walking_mpc.GetInputPort("reach_delay_steps"))
    builder.Connect(planner.GetOutputPort("hand_out_of_reach"),
                    walking_mpc.GetInputPort("hand_out_of_reach"))
    # The command unpacked into vectors, for logs (and today's controller inputs).
    command_vectors = builder.AddNamedSystem("hand_command_vectors", HandCommandVectors())
    builder.Connect(planner.GetOutputPort("hand_command"),
                    command_vectors.get_hand_command_input_port())
    stack.hand_planner = planner
    stack.hand_contact_free = not hand.contact_from_station
    stack.command_vectors = command_vectors
    return stack


def elbow_clearance_points() -> tuple:
    """The humanoid's points the whole-body controller keeps off the surfaces
    (:class:`~drake_handmpc.whole_body.clearance.ClearancePoint`): each elbow, the upper
    arm's far end in ``stations.arm_clearance.ARM_LINKS``, with the upper arm's radius
    (the larger of the two links that meet there)."""
    from drake_handmpc.stations.arm_clearance import ARM_LINKS
    from drake_handmpc.whole_body.clearance import ClearancePoint

    return tuple(ClearancePoint(name, end_B, radius) for name, end_B, radius in ARM_LINKS
                 if name.endswith("_upper_arm"))


def add_whole_body_controller(builder, station, plant, config, q0, *, hand: str,
                              connect_hand_force: bool = True, surface_boxes=()):
    """Adds the whole-body controller between the humanoid station's state, wrist force
    and actuation, for the contact hand ``hand`` (a scenario's ``hand.side``); returns
    it. Its references (``com_desired``, ``footstep_plan``) and
    hand inputs are left for :func:`connect_reference` and the hand connection; its
    ``hand_force_measured`` is the station's wrist sensor unless ``connect_hand_force`` is
    False (the hand contact phase of :func:`connect_hand_command` feeds it then).
    ``surface_boxes`` (the environment's :meth:`visual_boxes`) are the surfaces the
    controller keeps the elbows off (``config.arm_clearance``)."""
    from drake_handmpc.stations import humanoid
    from drake_handmpc.whole_body.controller import WholeBodyController

    controller = builder.AddNamedSystem(
        "controller", WholeBodyController(plant, config, q0, humanoid.SOLE_CORNERS_IN_SOLE,
                                          hand=hand, surface_boxes=tuple(surface_boxes),
                                          clearance_points=elbow_clearance_points()))
    builder.Connect(station.GetOutputPort("robot_state"), controller.GetInputPort("robot_state"))
    builder.Connect(controller.GetOutputPort("actuation"), station.GetInputPort("actuation"))
    if connect_hand_force:
        builder.Connect(station.GetOutputPort("hand_force_measured"),
                        controller.GetInputPort("hand_force_measured"))
    return controller


def connect_reference(builder, controller, com_desired, footstep_plan=None) -> None:
    """The controller follows ``com_desired`` (9,) and, when walking, ``footstep_plan``."""
    builder.Connect(com_desired, controller.GetInputPort("com_desired"))
    if footstep_plan is not None:
        builder.Connect(footstep_plan, controller.GetInputPort("footstep_plan"))


def connect_hand_command(builder, command_port, station, controller, *, plant, palm_frame,
                         hand_radius_m, contact_phase, press_depth_m, task_kp, task_kd,
                         period_s, sensor_noise_std_n=0.0) -> dict:
    """A hand planner's ``hand_command`` (``command_port``: the contact planner's or the
    reach commander's) to the whole-body controller, through the hand contact phase
    (:class:`~drake_handmpc.hand.contact_phase.HandContactPhase`): it turns the
    planner's surface command into the palm command the controller takes on its one
    ``hand_command`` port and senses the touch. Returns the phase's ports the logs and
    the planner use (``hand_target``, the palm target the controller follows;
    ``contact_phase``; ``hand_contact``, the touch) and the phase system under
    ``"system"``. The controller's ``hand_force_measured`` comes from the phase's
    ``hand_force_feedback`` (the sensor as it is when ``sensor_noise_std_n`` is 0, N)."""
    from drake_handmpc.hand.command_vectors import HandCommandVectors
    from drake_handmpc.hand.contact_phase import HandContactPhase

    phase = builder.AddNamedSystem("hand_contact_phase", HandContactPhase(
        plant, palm_frame, hand_radius_m, contact_phase, press_depth_m=press_depth_m,
        task_kp=task_kp, task_kd=task_kd, period_s=period_s,
        sensor_noise_std_n=sensor_noise_std_n))
    builder.Connect(command_port, phase.get_hand_command_input_port())
    builder.Connect(station.GetOutputPort("robot_state"), phase.get_robot_state_input_port())
    builder.Connect(station.GetOutputPort("hand_force_measured"),
                    phase.get_hand_force_measured_input_port())
    builder.Connect(phase.get_palm_command_output_port(), controller.GetInputPort("hand_command"))
    builder.Connect(phase.get_hand_force_feedback_output_port(),
                    controller.GetInputPort("hand_force_measured"))
    # The palm command as vectors: its target is the palm target the controller follows.
    palm_vectors = builder.AddNamedSystem("palm_command_vectors", HandCommandVectors())
    builder.Connect(phase.get_palm_command_output_port(),
                    palm_vectors.get_hand_command_input_port())
    return {
        "hand_target": palm_vectors.GetOutputPort("hand_target"),
        "contact_phase": phase.GetOutputPort("contact_phase"),
        "hand_contact": phase.get_hand_contact_output_port(),
        "system": phase,
    }


def humanoid_walking_mpc(scenario, plant, q0, instance):
    """The Stage-1 planner system of a humanoid scenario
    (:func:`drake_handmpc.stations.station.walking_planner`), started from the robot's
    actual feet and CoM at the positions ``q0`` (not added to any builder)."""
    from drake_handmpc.stations.station import walking_planner
    from drake_handmpc.walking.plan import Footholds

    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    feet = {
        side: plant.GetFrameByName(f"{side}_sole", instance).CalcPoseInWorld(
            context).translation()[:2].copy()
        for side in ("left", "right")
    }
    return walking_planner(
        scenario, initial_footholds=Footholds(left_xy=feet["left"], right_xy=feet["right"]),
        initial_com_xy=nominal_com(plant, q0)[:2])


def nominal_com(plant, q0) -> np.ndarray:
    """p_WCcm (3,) of the plant at the positions ``q0``, m."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    return plant.CalcCenterOfMassPositionInWorld(context).copy()


@dataclass(frozen=True)
class LoggedSignal:
    """One row of a log table: the log's name, the named port it reads, its size."""

    name: str
    port: str
    size: int


def add_loggers(builder, table, ports: dict, period_s: float) -> dict:
    """A VectorLogSink (named ``log_<name>``) for every row of ``table`` whose port is in
    ``ports``; returns ``{name: logger}``."""
    from pydrake.systems.primitives import LogVectorOutput

    if not math.isfinite(period_s) or period_s <= 0.0:
        raise ConfigError(f"log period_s={period_s!r} must be > 0")
    loggers = {}
    for row in table:
        port = ports.get(row.port)
        if port is None:
            continue
        logger = LogVectorOutput(port, builder, period_s)
        logger.set_name(f"log_{row.name}")
        loggers[row.name] = logger
    return loggers
