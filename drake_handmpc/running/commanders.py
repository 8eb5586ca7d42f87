"""Commanders: what drives the whole-body controller in each scenario task.

One small dataclass per task kind (``Scenario.task``), made from the scenario by
:func:`commander_for` and knowing how to add itself next to a humanoid station and its
controller:

- :class:`StandTask`: a constant CoM reference at the nominal stance;
- :class:`ReachTask`: the same, plus a scripted reach to one wall candidate that holds a
  force (``ReachCommander``, through the hand contact phase as the planner's command);
- :class:`WalkTask`: the walking stack (the Stage-1 MPC) with a zero N_D;
- :class:`DemoTask`: the walking stack with the hand contact planner (Algorithm 1),
  which talks to the station's hand interface.

A kind with no commander is refused with a ConfigError listing the known ones.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.core.errors import ConfigError


@dataclass
class CommanderParts:
    """What a commander added: the controller's references and the named signal ports
    that the log table reads (``com_desired``, ``footstep``, ``hand_mode``, ...)."""

    com_desired: typing.Any
    ports: dict = field(default_factory=dict)
    com_reference: typing.Any = None
    walking_mpc: typing.Any = None
    footstep_vector: typing.Any = None
    reach: typing.Any = None
    hand_planner: typing.Any = None
    command_vectors: typing.Any = None
    contact_phase: typing.Any = None


@dataclass
class StandTask:
    """Stand still: the CoM held at the nominal stance."""

    kind: typing.ClassVar[str] = "stand"
    # True: the station exports the hand interface (palm and shoulder kinematics) the
    # hand planner's stack reads.
    needs_hand_interface: typing.ClassVar[bool] = False

    @classmethod
    def from_scenario(cls, scenario) -> StandTask:
        return cls()

    def add(self, builder, station, controller) -> CommanderParts:
        from pydrake.systems.primitives import ConstantVectorSource

        from drake_handmpc.running.stacks import connect_reference, nominal_com

        com0 = nominal_com(station.plant, station.q0)
        reference = builder.AddNamedSystem(
            "com_reference", ConstantVectorSource(np.concatenate([com0, np.zeros(6)])))
        connect_reference(builder, controller, reference.get_output_port())
        return CommanderParts(com_desired=reference.get_output_port(),
                              ports={"com_desired": reference.get_output_port()},
                              com_reference=reference)


def add_contact_phase(builder, station, controller, scenario, command_port) -> dict:
    """The scenario's hand contact phase between ``command_port`` (a hand planner's
    ``hand_command``) and the controller (``stacks.connect_hand_command``)."""
    from drake_handmpc.running.stacks import connect_hand_command
    from drake_handmpc.stations import humanoid

    whole_body, hand = scenario.whole_body, scenario.hand
    plant = station.plant
    return connect_hand_command(
        builder, command_port, station.diagram, controller, plant=plant,
        palm_frame=plant.GetFrameByName(f"{hand.side}_palm", station.humanoid),
        hand_radius_m=humanoid.HAND_RADIUS_M, contact_phase=hand.contact_phase,
        press_depth_m=hand.press_depth_m,
        task_kp=whole_body.hand_position.kp, task_kd=whole_body.hand_position.kd,
        period_s=whole_body.control_period_s,
        sensor_noise_std_n=scenario.simulation.hand_force_noise_std_n)


@dataclass
class ReachTask(StandTask):
    """Stand, and reach one wall candidate with the hand and hold a force there."""

    kind: typing.ClassVar[str] = "reach"
    # The reach commander reads the palm where the reach begins; the hand contact phase
    # feeds the controller's force input.
    needs_hand_interface: typing.ClassVar[bool] = True
    scenario: typing.Any = None

    @classmethod
    def from_scenario(cls, scenario) -> ReachTask:
        scenario.reach_candidate()  # refuses a scenario with nothing to reach
        return cls(scenario=scenario)

    def add(self, builder, station, controller) -> CommanderParts:
        from drake_handmpc.hand.command_vectors import HandCommandVectors
        from drake_handmpc.hand.reach import ReachCommander
        from drake_handmpc.stations import humanoid

        parts = super().add(builder, station, controller)
        scenario = self.scenario
        config = scenario.hand.reach
        reach = builder.AddNamedSystem("reach", ReachCommander(
            scenario.reach_candidate(), hand_radius_m=humanoid.HAND_RADIUS_M,
            press_depth_m=scenario.hand.press_depth_m, force_n=config.force_n,
            start_s=config.start_s, approach_s=config.approach_s, hold_s=config.hold_s,
            period_s=scenario.whole_body.control_period_s))
        builder.Connect(station.diagram.GetOutputPort("hand_position"),
                        reach.get_hand_position_input_port())
        command = reach.get_hand_command_output_port()
        phase = add_contact_phase(builder, station, controller, scenario, command)
        builder.Connect(phase["hand_contact"], reach.get_hand_contact_input_port())
        vectors = builder.AddNamedSystem("reach_command_vectors", HandCommandVectors())
        builder.Connect(command, vectors.get_hand_command_input_port())
        parts.reach = reach
        parts.contact_phase = phase["system"]
        parts.ports.update({
            "hand_mode": vectors.GetOutputPort("hand_mode"),
            "hand_force_desired": vectors.GetOutputPort("hand_force_desired"),
            "hand_target": phase["hand_target"],
            "contact_phase": phase["contact_phase"],
        })
        return parts


@dataclass
class WalkTask:
    """Walk with the Stage-1 MPC at the scenario's velocity; no hand (N_D = 0)."""

    kind: typing.ClassVar[str] = "walk"
    needs_hand_interface: typing.ClassVar[bool] = False
    scenario: typing.Any = None

    @classmethod
    def from_scenario(cls, scenario):
        return cls(scenario=scenario)

    def _hand(self):
        return None

    def add(self, builder, station, controller) -> CommanderParts:
        from drake_handmpc.running.stacks import (
            add_walking_stack,
            connect_reference,
            humanoid_walking_mpc,
        )
        from drake_handmpc.walking.system import FootstepPlanVector

        scenario = self.scenario
        mpc_system = humanoid_walking_mpc(scenario, station.plant, station.q0, station.humanoid)
        stack = add_walking_stack(
            builder, station.diagram, mpc_system, robot=scenario.robot, mpc=scenario.mpc,
            hand=self._hand(),
            reach_delay_steps=scenario.walk_reach_delay_steps)
        walking_mpc = stack.walking_mpc
        connect_reference(builder, controller, walking_mpc.GetOutputPort("com_desired"),
                          walking_mpc.GetOutputPort("footstep_plan"))
        footstep_vector = builder.AddNamedSystem("footstep_vector", FootstepPlanVector(
            walking_mpc.GetOutputPort("footstep_plan").Allocate()))
        builder.Connect(walking_mpc.GetOutputPort("footstep_plan"),
                        footstep_vector.get_footstep_plan_input_port())
        parts = CommanderParts(
            com_desired=walking_mpc.GetOutputPort("com_desired"), com_reference=walking_mpc,
            walking_mpc=walking_mpc, footstep_vector=footstep_vector,
            hand_planner=stack.hand_planner, command_vectors=stack.command_vectors,
            ports={"com_desired": walking_mpc.GetOutputPort("com_desired"),
                   "footstep": footstep_vector.get_footstep_vector_output_port(),
                   **{name: walking_mpc.GetOutputPort(name)
                      for name in ("walking_plan", "footstep_plan", "zmp_slack")}})
        if stack.hand_planner is not None:
            planner = stack.hand_planner
            hand_ports = add_contact_phase(builder, station, controller, scenario,
                                           planner.GetOutputPort("hand_command"))
            if stack.hand_contact_free:
                builder.Connect(hand_ports["hand_contact"], planner.GetInputPort("hand_contact"))
            vectors = stack.command_vectors
            parts.contact_phase = hand_ports["system"]
            parts.ports.update({
                "hand_mode": vectors.GetOutputPort("hand_mode"),
                "hand_force_desired": vectors.GetOutputPort("hand_force_desired"),
                "hand_target": hand_ports["hand_target"],
                "contact_phase": hand_ports["contact_phase"],
                "chosen_contact": vectors.GetOutputPort("chosen_contact"),
                "planner_status": stack.hand_planner.GetOutputPort("planner_status"),
            })
        return parts


@dataclass
class DemoTask(WalkTask):
    """Walk, pushed toward the wall, with the hand contact planner (Algorithm 1)."""

    kind: typing.ClassVar[str] = "demo"
    needs_hand_interface: typing.ClassVar[bool] = True

    def _hand(self):
        from drake_handmpc.running.stacks import HandStack

        scenario = self.scenario
        candidates = scenario.contact_candidates()
        return HandStack(candidates=candidates, planner=scenario.contact_planner,
                         config=scenario.hand, enabled=scenario.hand_enabled,
                         contact_from_station=False)


COMMANDERS = {kind.kind: kind for kind in (StandTask, WalkTask, ReachTask, DemoTask)}
"""Scenario task kind -> its commander class."""


def commander_for(scenario):
    """The commander of ``scenario.task``; raises ConfigError for a kind with none."""
    kind = COMMANDERS.get(scenario.task)
    if kind is None:
        raise ConfigError(f"task={scenario.task!r} has no commander; known: {sorted(COMMANDERS)}")
    return kind.from_scenario(scenario)
