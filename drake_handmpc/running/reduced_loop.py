"""The reduced closed loop: a scenario with ``plant: lipm`` (the Stage-1 MPC on the LIPM
plant, its surfaces, its push and, with ``task: demo``, the hand planner and a kinematic
hand), as package code a user can build on.

:func:`add_lipm_walk` adds the reduced station (:func:`drake_handmpc.stations.station.
make_reduced_station`) and the walking stack of a scenario to a caller's
``DiagramBuilder``; :func:`drake_handmpc.running.simulation.simulate` runs it (with the
loggers of ``simulation.REDUCED_LOG_TABLE``, the integrator of
:func:`configure_integrator`) as it runs the humanoid, and
:func:`drake_handmpc.running.closed_loop.run_closed_loop` adds the summary. The shipped
scenarios ``lipm_push`` and ``lipm_walk`` (``scenarios/lipm.yaml``) are what
``drake-handmpc lipm-push`` and ``lipm-walk`` run; :func:`lipm_push_scenario` is the
first with fields replaced.

A fall is the :class:`~drake_handmpc.stations.lipm_plant.LipmPlant` criterion: the
capture point more than 0.5 m outside the region of LIPM ZMPs the feet and the applied
hand force can give (so leaning on the wall through the hand is not a fall), or the
CoM closer than a surface's ``body_clearance_m`` (a wall's: 0.25 m) to its face (the
trunk touches it). The run stops ``falls.FALL_STOP_MARGIN_S`` after the fall.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from drake_handmpc.core.config import PushConfig, RobotConfig
from drake_handmpc.running.stacks import HandStack

LOG_PERIOD_S = 0.005
"""Sampling period of the shipped reduced scenarios' logs (their ``simulation.log_period_s``), s."""
INTEGRATOR_MAX_STEP_S = 0.01
"""Largest step of the reduced loop's integrator (Drake's default RK3 with error
control), s: a tenth of the default MPC period (0.1 s)."""
INTEGRATOR_TARGET_ACCURACY = 1e-7
"""The reduced loop's integrator target accuracy (Drake's relative error measure): the
CoM of the shipped ``lipm_push`` (110 / 135 / 160 N, with and without the hand) and
``lipm_walk`` runs stays within 4.8e-7 m of a Runge-Kutta 5 reference at 1e-12, where
1e-5 was up to 3.0e-5 m off and 1e-6 up to 6.3e-6 m."""


def configure_integrator(simulator) -> None:
    """Sets the integrator of a reduced closed loop's simulator (``INTEGRATOR_*``): error
    control suits these dynamics, Lipschitz (the ZMP being a projection), with only the
    inputs jumping, at the MPC ticks and the push edges."""
    integrator = simulator.get_mutable_integrator()
    integrator.set_maximum_step_size(INTEGRATOR_MAX_STEP_S)
    integrator.set_target_accuracy(INTEGRATOR_TARGET_ACCURACY)


@dataclass
class LipmWalkHandles:
    """The systems :func:`add_lipm_walk` added (all inside one builder): the reduced
    station (``station``, a ReducedStation; ``plant`` and ``push_source`` are inside it)
    and the walking stack."""

    walking_mpc: object
    plant: object
    reach_delay_source: object
    push_source: object
    loggers: dict = field(default_factory=dict)
    station: object = None
    stack: object = None
    robot: RobotConfig | None = None


def reduced_robot(scenario) -> RobotConfig:
    """The LIPM model of a reduced scenario: ``scenario.robot``, or with
    ``robot_from_plant`` the humanoid plant's (``humanoid.lipm_model``)."""
    if not scenario.robot_from_plant:
        return scenario.robot
    from pydrake.systems.framework import DiagramBuilder

    from drake_handmpc.stations.humanoid import lipm_model
    from drake_handmpc.stations.station import add_scenario_plant

    plant, scene_graph, instance, q0 = add_scenario_plant(DiagramBuilder(), scenario)
    return lipm_model(plant, scene_graph, instance, q0)


def add_lipm_walk(builder, scenario) -> LipmWalkHandles:
    """Adds the reduced station and the walking stack of ``scenario`` (``plant: lipm``) to
    ``builder``; with ``task: demo`` the hand planner (the scenario's candidates,
    ``contact_planner``, ``hand``, ``hand_enabled``) drives the station's hand.

    Connections: station ``com_state`` -> MPC ``com_state``; MPC ``com_desired``
    and ``footstep_plan`` -> station; without the hand a constant N_D
    (``scenario.walk_reach_delay_steps``) -> MPC ``reach_delay_steps``, and the station's
    ``hand_force`` and ``hand_point`` stay free (zero hand force) for the caller.
    """
    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.running.stacks import add_walking_stack
    from drake_handmpc.stations.station import make_reduced_station, walking_planner

    scenario = scenario.validate()
    if scenario.plant != "lipm":
        raise ConfigError(f"plant={scenario.plant!r}: add_lipm_walk builds plant 'lipm'")
    robot = reduced_robot(scenario)
    mpc_system = walking_planner(scenario, robot)
    station = make_reduced_station(scenario, mpc_system.planner.initial_footholds(), robot=robot)
    builder.AddSystem(station.diagram)
    hand = None
    if scenario.task == "demo":
        hand = HandStack(candidates=scenario.contact_candidates(),
                         planner=scenario.contact_planner, config=scenario.hand,
                         enabled=scenario.hand_enabled)
    stack = add_walking_stack(
        builder, station.diagram, mpc_system, robot=robot, mpc=scenario.mpc, hand=hand,
        reach_delay_steps=scenario.walk_reach_delay_steps)
    return LipmWalkHandles(walking_mpc=stack.walking_mpc, plant=station.plant,
                           reach_delay_source=stack.reach_delay_source,
                           push_source=station.push_source, station=station, stack=stack,
                           robot=robot)


DEFAULT_PUSH_FORCE_N = 135.0
"""``lipm_push``'s push toward the wall, N (over ``DEFAULT_PUSH_DURATION_S``)."""
DEFAULT_PUSH_START_S = 1.7
"""Push onset, s: 0.7 s into the first single support, on the left (wall-side) foot."""
DEFAULT_PUSH_DURATION_S = 0.1
"""Push length, s."""


def default_push(force_n: float = DEFAULT_PUSH_FORCE_N) -> PushConfig:
    """``lipm_push``'s push with another force: toward the wall (+y) at
    ``DEFAULT_PUSH_START_S``."""
    return PushConfig(force_n=force_n, start_s=DEFAULT_PUSH_START_S,
                      duration_s=DEFAULT_PUSH_DURATION_S, direction=[0.0, 1.0]).validate("push")


def shipped_scenario_with(name: str, *, duration_s: float | None = None, **fields):
    """The shipped scenario ``name`` with the given Scenario fields replaced and its
    ``simulation.duration_s`` set (None: keep either); validated."""
    from drake_handmpc.scenarios.scenario import load_scenario

    scenario = dataclasses.replace(load_scenario(None, name), **{
        key: value for key, value in fields.items() if value is not None})
    if duration_s is not None:
        scenario.simulation = dataclasses.replace(scenario.simulation, duration_s=duration_s)
    return scenario.validate()


def lipm_push_scenario(*, push: PushConfig | None = None, hand_enabled: bool | None = None,
                       duration_s: float | None = None, surfaces=None, mpc=None,
                       contact_planner=None, robot: RobotConfig | None = None):
    """The shipped ``lipm_push`` scenario with the given fields replaced (None: keep)."""
    return shipped_scenario_with(
        "lipm_push", duration_s=duration_s, push=push, hand_enabled=hand_enabled,
        surfaces=surfaces, mpc=mpc, contact_planner=contact_planner, robot=robot)
