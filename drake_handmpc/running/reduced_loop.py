"""The reduced closed loop: a scenario with ``plant: lipm`` (the Stage-1 MPC on the LIPM
plant, its surfaces, its push and, with ``task: demo``, the hand planner and a kinematic
hand), as package code a user can build on.

:func:`add_lipm_walk` adds the reduced station (:func:`drake_handmpc.stations.station.
make_reduced_station`) and the walking stack of a scenario to a caller's
``DiagramBuilder``; :func:`build_lipm_push_diagram` adds loggers;
:func:`run_lipm_push` simulates it and returns the log, the summary and every MPC plan.
The shipped scenarios ``lipm_push`` and ``lipm_walk`` (``scenarios/lipm.yaml``) are what
``drake-handmpc lipm-push`` and ``lipm-walk`` run; :func:`lipm_push_scenario` is the
first with fields replaced.

A fall is the :class:`~drake_handmpc.stations.lipm_plant.LipmPlant` criterion: the
capture point more than 0.5 m outside the region of LIPM ZMPs the feet and the applied
hand force can give (so leaning on the wall through the hand is not a fall), or the
CoM closer than a surface's ``body_clearance_m`` (a wall's: 0.25 m) to its face (the
trunk touches it). :func:`run_lipm_push` stops at the fall.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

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


def add_lipm_walk(builder, scenario, *, reach_delay_steps: int = 0) -> LipmWalkHandles:
    """Adds the reduced station and the walking stack of ``scenario`` (``plant: lipm``) to
    ``builder``; with ``task: demo`` the hand planner (the scenario's candidates,
    ``contact_planner``, ``hand_planner``, ``hand_enabled``) drives the station's hand.

    Connections: station ``com_state`` -> MPC ``com_state``; MPC ``com_desired``
    and ``footstep_plan`` -> station; without the hand a constant N_D
    (``reach_delay_steps``) -> MPC ``reach_delay_steps``, and the station's
    ``hand_force`` and ``hand_point`` stay free (zero hand force) for the caller.
    """
    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.running.stacks import add_walking_stack
    from drake_handmpc.stations.station import make_reduced_station, reduced_walking_planner

    scenario = scenario.validate()
    if scenario.plant != "lipm":
        raise ConfigError(f"plant={scenario.plant!r}: add_lipm_walk builds plant 'lipm'")
    robot = reduced_robot(scenario)
    mpc_system = reduced_walking_planner(scenario, robot)
    station = make_reduced_station(scenario, mpc_system.mpc.initial_footholds(), robot=robot)
    builder.AddSystem(station.diagram)
    hand = None
    if scenario.task == "demo":
        hand = HandStack(candidates=scenario.contact_candidates(),
                         planner=scenario.contact_planner, system=scenario.hand_planner,
                         enabled=scenario.hand_enabled)
    stack = add_walking_stack(
        builder, station.diagram, mpc_system, robot=robot, mpc=scenario.mpc, hand=hand,
        reach_delay_steps=reach_delay_steps)
    return LipmWalkHandles(walking_mpc=stack.walking_mpc, plant=station.plant,
                           reach_delay_source=stack.reach_delay_source,
                           push_source=station.push_source, station=station, stack=stack,
                           robot=robot)


def logged_signals(loggers: dict, root_context) -> dict:
    """``{"times_s": (T,), name: (T, n)}`` from named VectorLogSinks sampled at one period."""
    log = {}
    for name, logger in loggers.items():
        data = logger.FindLog(root_context)
        log["times_s"] = data.sample_times().copy()
        log[name] = data.data().T.copy()
    return log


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


LIPM_PUSH_LOGGED = ("com_state", "zmp", "foot_state", "fallen", "com_desired", "push_force",
                    "hand_mode", "chosen_contact", "reach_delay_steps", "hand_force_desired",
                    "hand_force", "hand_position", "hand_contact", "slip_count")
"""The signals ``lipm-push`` logs every ``simulation.log_period_s``, by port name."""


@dataclass
class LipmPushHandles:
    walk: object
    planner: object
    hand: object
    loggers: dict = field(default_factory=dict)


def build_lipm_push_diagram(scenario):
    """The reduced closed loop of a ``task: demo`` scenario with its loggers; returns
    (diagram, handles)."""
    from pydrake.systems.framework import DiagramBuilder

    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.running.stacks import LoggedSignal, add_loggers

    if scenario.task != "demo":
        raise ConfigError(f"task={scenario.task!r}: the reduced push loop runs task 'demo'")
    builder = DiagramBuilder()
    walk = add_lipm_walk(builder, scenario)
    station, stack = walk.station.diagram, walk.stack
    ports = {station.get_output_port(i).get_name(): station.get_output_port(i)
             for i in range(station.num_output_ports())}
    ports["com_desired"] = stack.walking_mpc.get_com_desired_output_port()
    ports["reach_delay_steps"] = stack.hand_planner.get_reach_delay_steps_output_port()
    for name in ("hand_mode", "chosen_contact", "hand_force_desired"):
        ports[name] = stack.command_vectors.GetOutputPort(name)
    table = [LoggedSignal(name, name, 0) for name in LIPM_PUSH_LOGGED]
    handles = LipmPushHandles(walk=walk, planner=stack.hand_planner, hand=walk.station.hand,
                              loggers=add_loggers(builder, table, ports,
                                                  scenario.simulation.log_period_s))
    return builder.Build(), handles


def run_lipm_push(scenario=None, *, progress: bool = False) -> dict:
    """Simulates a reduced ``task: demo`` scenario (default: the shipped ``lipm_push``);
    returns ``{"summary", "log", "plans"}``.

    The run ends at ``simulation.duration_s`` or ``falls.FALL_STOP_MARGIN_S`` after the
    plant's fall flag rises (past a fall the reduced model has no meaning: it would lean
    through the wall); the summary is computed up to the fall time.
    ``plans`` holds the walking plan of every MPC tick; ``log`` the signals
    sampled every ``simulation.log_period_s`` plus ``hand_zmp_shift`` (the Delta Z the
    applied hand force gives through eq. 7), ``plan_times_s`` and ``plan_slack``.
    """

    from pydrake.systems.analysis import Simulator

    from drake_handmpc.core.lipm import delta_zmp
    from drake_handmpc.running.run_folder import cut_log_at

    scenario = (scenario or lipm_push_scenario()).validate()
    push = scenario.push
    duration_s = scenario.simulation.duration_s
    diagram, handles = build_lipm_push_diagram(scenario)
    robot = handles.walk.robot
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant = handles.walk.plant
    plant_context = plant.GetMyContextFromRoot(root)
    mpc_system = handles.walk.walking_mpc
    mpc_context = mpc_system.GetMyContextFromRoot(root)
    plan_list, fall_stop, wall_time = simulate_collecting_plans(
        simulator, plant, mpc_system, duration_s, scenario.mpc.period_s, label="lipm-push",
        progress=progress)
    log = logged_signals(handles.loggers, root)
    com = log["com_state"]
    com_xyz = np.column_stack([com[:, :2], np.full(len(com), robot.com_height_m)])
    log["hand_zmp_shift"] = delta_zmp(robot.mass_kg, com_xyz, log["com_desired"][:, 6:8],
                                      log["hand_position"], log["hand_force"])
    log["plan_times_s"] = np.array([p.start_time_s for p in plan_list])
    log["plan_slack"] = np.array([p.slack for p in plan_list])
    log["plan_failed"] = np.array([p.failed for p in plan_list])
    # The plant's own state says whether and why it fell; the monitor saw when.
    fall_reason = plant.fall_reason(plant_context)
    fall_time = fall_stop.fall_time_s
    judged_plans = [p for p in plan_list
                    if fall_time is None or p.start_time_s <= fall_time + 1e-9]
    summary = _summary(cut_log_at(log, fall_time), judged_plans, handles, root, scenario,
                       fall_reason, fall_time, mpc_system.failure_count(mpc_context))
    summary["sim_time_s"] = float(root.get_time())
    summary["wall_time_s"] = float(wall_time)
    from drake_handmpc.running.closed_loop import stage1_keys

    contact_time = summary["contact_time_s"]
    window = [p for p in judged_plans if p.start_time_s >= push.start_s - 1e-9
              and (contact_time is None or p.start_time_s <= contact_time + 1e-9)]
    summary.update(stage1_keys(scenario.mpc, scenario.contact_planner, max(
        (float(np.max(np.abs(p.slack))) for p in window), default=0.0)))
    return {"summary": summary, "log": log, "plans": plan_list}


def simulate_collecting_plans(simulator, plant, mpc_system, duration_s: float, period_s: float,
                              *, label: str, progress: bool = False, finish: bool = False):
    """Runs a reduced closed loop for ``duration_s`` s, stopping ``falls.FALL_STOP_MARGIN_S``
    after the plant's latched fall; returns ``(plans, fall_stop, wall_time_s)``.

    Sets the integrator (``INTEGRATOR_*``; error control suits these dynamics: they are
    Lipschitz, the ZMP being a projection, and only inputs jump, at the MPC ticks and the
    push edges) and the fall
    monitor, then advances tick by tick: the MPC update at k T runs at the start of the
    step after AdvanceTo(k T), so half a period later the plan of k T is stored. ``plans``
    holds the walking plan of every MPC tick, in time order. ``finish`` advances to
    ``duration_s`` once more after the last tick when no fall stopped the run.
    """
    import time

    from drake_handmpc.stations.falls import FallStop

    integrator = simulator.get_mutable_integrator()
    integrator.set_maximum_step_size(INTEGRATOR_MAX_STEP_S)
    integrator.set_target_accuracy(INTEGRATOR_TARGET_ACCURACY)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(root)
    mpc_context = mpc_system.GetMyContextFromRoot(root)
    fall_stop = FallStop(
        lambda _root: plant.get_fallen_output_port().Eval(plant_context)[0] > 0.5,
        plant, latched=True)
    simulator.set_monitor(fall_stop)
    start = time.perf_counter()
    simulator.Initialize()
    ticks = int(math.floor(duration_s / period_s + 1e-9))
    bar = None
    if progress:
        from drake_handmpc.running.run_folder import sim_progress

        bar = sim_progress(duration_s, label)
    plans = {}
    for k in range(ticks + 1):
        simulator.AdvanceTo(min((k + 0.5) * period_s, duration_s))
        plan = mpc_system.current_plan(mpc_context)
        plans[round(plan.start_time_s / period_s)] = plan
        if bar is not None:
            bar.update(root.get_time() - bar.n)
        if fall_stop.stopped:
            break
    if finish and not fall_stop.stopped:
        simulator.AdvanceTo(duration_s)
    if bar is not None:
        bar.close()
    return [plans[key] for key in sorted(plans)], fall_stop, time.perf_counter() - start


def mode_sequence(modes) -> list[str]:
    """The logged ``hand_mode`` samples as the list of modes visited, repeats merged."""
    from drake_handmpc.hand.command import HandMode

    names = []
    for value in np.asarray(modes, dtype=float).reshape(-1):
        name = HandMode(int(round(value))).name
        if not names or names[-1] != name:
            names.append(name)
    return names


def _summary(log, plans, handles, root, scenario, fall_reason, fall_time_s,
             mpc_failures) -> dict:
    from drake_handmpc.hand.command import HandMode

    t = log["times_s"]
    push, hand_enabled = scenario.push, scenario.hand_enabled
    candidates = scenario.contact_candidates()
    names = [c.name for c in candidates]
    state = handles.planner.planner_state(handles.planner.GetMyContextFromRoot(root))
    chosen = log["chosen_contact"][:, 0]
    chosen_indices = sorted({int(c) for c in chosen if c >= 0})
    in_contact = log["hand_contact"][:, 0] > 0.5
    modes = np.round(log["hand_mode"][:, 0]).astype(int)
    force_norm = np.linalg.norm(log["hand_force"], axis=1)
    # The applied force's component along the chosen candidate's normal, per sample, N.
    normals = np.array([c.normal for c in candidates], dtype=float)
    index = np.round(chosen).astype(int) if chosen.size else np.zeros(0, dtype=int)
    valid = (index >= 0) & (index < len(normals)) & in_contact
    force_normal = np.sum(log["hand_force"][valid] * normals[index[valid]], axis=1)
    fell = fall_reason is not None
    released = np.flatnonzero((modes[1:] == HandMode.RELEASING) & (modes[:-1] != modes[1:]))
    relaxed = sum(1 for p in plans if "constraint softened" in p.status)
    return {
        "command": "lipm-push",
        "fell": fell,
        "fall_reason": fall_reason,
        "fall_time_s": float(fall_time_s) if fell else None,
        "hand_enabled": bool(hand_enabled),
        "chosen_contact": (names[chosen_indices[0]] if chosen_indices else None),
        "chosen_contacts": [names[i] for i in chosen_indices],
        "mode_sequence": mode_sequence(log["hand_mode"][:, 0]),
        "contact_time_s": float(t[np.argmax(in_contact)]) if in_contact.any() else None,
        "contact_duration_s": float(np.sum(in_contact) * scenario.simulation.log_period_s),
        "release_time_s": float(t[released[0] + 1]) if released.size else None,
        # Over the samples in contact, as on the humanoid: null without contact.
        "max_hand_force_n": (float(np.max(force_norm[in_contact])) if np.any(in_contact)
                             else None),
        "max_hand_normal_force_n": float(np.max(force_normal)) if force_normal.size else None,
        "slip_ticks": int(log["slip_count"][-1, 0]),
        "max_slack_m": float(np.max(np.abs(log["plan_slack"]))) if plans else None,
        "final_slack_m": float(np.max(np.abs(log["plan_slack"][-1]))) if plans else None,
        "max_com_y_m": float(np.max(log["com_state"][:, 1])),
        "miqp_solves": int(state.miqp_solves),
        "planner_last_reason": str(state.last_reason) or None,
        "force_qp_solves": int(state.force_solves),
        "force_qp_infeasible": int(state.force_infeasible),
        "mpc_failures": int(mpc_failures),
        "mpc_solves_terminal_softened": int(relaxed),
        "push_force_n": float(push.force_n),
        "push_start_s": float(push.start_s),
        "push_duration_s": float(push.duration_s),
        "push_impulse_ns": float(push.force_n * push.duration_s),
    }
