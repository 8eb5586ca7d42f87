"""Simulating a scenario on either plant: its diagram (a station, what drives it, loggers
from the station's table), the one run loop, and the one log of numpy arrays.

:func:`populate_diagram` adds to a caller's builder the station of ``scenario.plant``
(:func:`drake_handmpc.stations.station.make_station`) and what drives it: on the humanoid
the whole-body controller and the commander of the scenario's task
(:mod:`drake_handmpc.running.commanders`); on the reduced model (``plant: lipm``) the
walking stack (:func:`drake_handmpc.running.reduced_loop.add_lipm_walk`). Loggers come from
the station's table (``LOG_TABLES``: ``SIMULATION_LOG_TABLE``, ``REDUCED_LOG_TABLE``), one
per row whose port the diagram has. :func:`build_diagram` builds it; :func:`simulate` runs
it through :func:`run_loop` and returns a
:class:`~drake_handmpc.running.run_log.SimulationLog`. No visualizer is ever
added.
"""

import dataclasses
import math
import typing
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.running.run_log import NO_FALL, SimulationLog
from drake_handmpc.running.stacks import LoggedSignal, add_loggers


@dataclass
class DiagramHandles:
    """The systems inside a scenario diagram, for reading their outputs and contexts.

    ``loggers`` maps a signal name (the keys of :class:`SimulationLog` arrays) to its
    VectorLogSink. Entries that a task or a plant does not have are None (the reduced
    model has no scene graph, controller, sensor or CoM estimator; its ``plant`` is the
    LipmPlant, ``robot`` its LIPM model and ``hand`` its kinematic hand).
    ``fall_system`` is the system whose ``fall_signals`` or ``fallen`` output says whether
    the robot fell (:func:`drake_handmpc.stations.falls.stop_at_fall`), checked every
    ``fall_check_period_s`` (None: after every step).
    """

    plant: typing.Any
    scene_graph: typing.Any = None
    humanoid: typing.Any = None  # ModelInstanceIndex
    q0: np.ndarray | None = None
    controller: typing.Any = None
    hand_force_sensor: typing.Any = None
    com_estimator: typing.Any = None
    push: typing.Any = None
    fall_monitor: typing.Any = None
    com_reference: typing.Any = None
    station: typing.Any = None
    walking_mpc: typing.Any = None
    reach: typing.Any = None
    footstep_vector: typing.Any = None
    hand_planner: typing.Any = None
    hand_kinematics: typing.Any = None
    loggers: dict = field(default_factory=dict)
    kind: str = "humanoid"  # scenario.plant
    robot: typing.Any = None  # the reduced model's RobotConfig
    hand: typing.Any = None  # the reduced model's kinematic hand
    fall_system: typing.Any = None
    fall_check_period_s: float | None = None


SIMULATION_LOG_TABLE = (
    LoggedSignal("state", "robot_state", 0),  # size: the plant's nq + nv
    LoggedSignal("com", "com_state", 6),
    LoggedSignal("com_desired", "com_desired", 9),
    LoggedSignal("hand_force_measured", "hand_force_measured", 3),
    LoggedSignal("hand_force_true", "hand_force_true", 3),
    LoggedSignal("hand_slip_speed", "hand_slip_speed", 1),
    LoggedSignal("actuation", "actuation", 0),  # size: the plant's actuators
    LoggedSignal("fall_signals", "fall_signals", 2),
    LoggedSignal("footstep", "footstep", 8),
    LoggedSignal("hand_mode", "hand_mode", 1),
    LoggedSignal("hand_force_desired", "hand_force_desired", 3),
    LoggedSignal("hand_target", "hand_target", 3),
    LoggedSignal("chosen_contact", "chosen_contact", 1),
    LoggedSignal("hand_touches", "hand_touches", 1),
    LoggedSignal("contact_phase", "contact_phase", 2),
    LoggedSignal("push_force", "push_force", 3),
)
"""What a humanoid run logs: (log name, named port, size; 0: sized by the plant). A row
whose port the diagram lacks (no footstep plan when standing, no hand command when
walking) is not logged; :class:`SimulationLog` gives it zeros."""

REDUCED_LOG_TABLE = (
    LoggedSignal("com", "com_state", 6),
    LoggedSignal("com_desired", "com_desired", 9),
    LoggedSignal("push_force", "push_force", 3),
    LoggedSignal("zmp", "zmp", 2),
    LoggedSignal("foot_state", "foot_state", 6),
    LoggedSignal("fallen", "fallen", 1),
    LoggedSignal("hand_mode", "hand_mode", 1),
    LoggedSignal("chosen_contact", "chosen_contact", 1),
    LoggedSignal("reach_delay_steps", "reach_delay_steps", 1),
    LoggedSignal("hand_force_desired", "hand_force_desired", 3),
    LoggedSignal("hand_force_true", "hand_force", 3),
    LoggedSignal("palm_position", "hand_position", 3),
    LoggedSignal("hand_contact", "hand_contact", 1),
    LoggedSignal("slip_count", "slip_count", 1),
)
"""What a reduced run logs, by the same log names where the meaning is the humanoid's
(the kinematic hand's applied force is ``hand_force_true``, its point
``palm_position``). A row whose port the diagram lacks (no hand with ``task: walk``) is not
logged, and its field of :class:`SimulationLog` is None."""

LOG_TABLES = {"humanoid": SIMULATION_LOG_TABLE, "lipm": REDUCED_LOG_TABLE}
"""The log table of each station (``scenario.plant``)."""

OUTER_EXPORTS = ("robot_state", "com_state", "com_desired", "hand_force_measured",
                 "hand_force_true", "actuation", "controller_status", "contact_results",
                 "body_poses", "fall_signals", "query_object", "walking_plan", "footstep_plan",
                 "zmp_slack", "planner_status")
"""The output ports a scenario diagram exports, by name, when it has them."""


def build_diagram(scenario):
    """Builds the scenario's Diagram; returns ``(diagram, DiagramHandles)``.

    Exported ports of the reduced model: its station's outputs and ``com_desired`` (and
    with the hand planner ``reach_delay_steps``, ``hand_mode``, ``chosen_contact``,
    ``hand_force_desired``). Of the humanoid (``OUTER_EXPORTS``): outputs
    ``robot_state`` (plant state), ``com_state`` (6), ``com_desired`` (9),
    ``hand_force_measured`` (3), ``hand_force_true`` (3), ``actuation`` (31), ``controller_status``,
    ``contact_results``, ``fall_signals`` (2), ``body_poses``, ``query_object``; and for
    walking ``walking_plan``, ``footstep_plan``, ``zmp_slack``; with the hand planner
    ``planner_status``.
    """
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    handles = populate_diagram(builder, scenario)
    diagram = builder.Build()
    diagram.set_name(f"scenario_{scenario.name}")
    return diagram, handles


def populate_diagram(builder, scenario):
    """Adds the scenario's systems to ``builder`` (not built); returns DiagramHandles.

    The station of ``scenario.plant`` (``handles.station``, a Diagram with named ports, see
    :mod:`drake_handmpc.stations.station`) and what drives it: on the humanoid the
    whole-body controller and the commander of ``scenario.task``; on the reduced model the
    walking stack (with ``task: demo`` the hand planner too). Loggers come from the
    station's table (``LOG_TABLES``); the humanoid's exported ports are those listed in
    :func:`build_diagram`, the reduced model's are its station's outputs.
    """
    scenario = scenario.validate()
    if scenario.plant == "lipm":
        return _populate_reduced(builder, scenario)
    return _populate_humanoid(builder, scenario)


def _populate_reduced(builder, scenario):
    from drake_handmpc.running.reduced_loop import add_lipm_walk

    walk = add_lipm_walk(builder, scenario)
    station, stack = walk.station.diagram, walk.stack
    ports = {station.get_output_port(i).get_name(): station.get_output_port(i)
             for i in range(station.num_output_ports())}
    ports["com_desired"] = stack.walking_mpc.get_com_desired_output_port()
    if stack.hand_planner is not None:
        ports["reach_delay_steps"] = stack.hand_planner.get_reach_delay_steps_output_port()
        for name in ("hand_mode", "chosen_contact", "hand_force_desired"):
            ports[name] = stack.command_vectors.GetOutputPort(name)
    for name, port in ports.items():
        builder.ExportOutput(port, name)
    loggers = add_loggers(builder, REDUCED_LOG_TABLE, ports, scenario.simulation.log_period_s)
    return DiagramHandles(
        plant=walk.plant, station=station, walking_mpc=stack.walking_mpc,
        hand_planner=stack.hand_planner, push=walk.push_source, loggers=loggers, kind="lipm",
        robot=walk.robot, hand=walk.station.hand, fall_system=walk.plant)


def _populate_humanoid(builder, scenario):
    from drake_handmpc.running.commanders import commander_for
    from drake_handmpc.running.stacks import add_whole_body_controller
    from drake_handmpc.stations.station import make_humanoid_station

    commander = commander_for(scenario)
    station = make_humanoid_station(
        scenario, hand_interface=commander.needs_hand_interface)
    builder.AddSystem(station.diagram)
    plant = station.plant
    if scenario.robot_from_plant:
        from drake_handmpc.stations.humanoid import lipm_model

        scenario = dataclasses.replace(scenario, robot=lipm_model(
            plant, station.scene_graph, station.humanoid, station.q0))
        commander = commander_for(scenario)
    # With the hand interface the hand contact phase feeds the controller's force input.
    controller = add_whole_body_controller(
        builder, station.diagram, plant, scenario.whole_body, station.q0,
        hand=scenario.hand.side, connect_hand_force=not commander.needs_hand_interface,
        surface_boxes=scenario.environment().visual_boxes())
    parts = commander.add(builder, station, controller)

    ports = {station.diagram.get_output_port(i).get_name(): station.diagram.get_output_port(i)
             for i in range(station.diagram.num_output_ports())}
    ports.update({"actuation": controller.GetOutputPort("actuation"),
                  "controller_status": controller.GetOutputPort("controller_status")})
    ports.update(parts.ports)
    for name in OUTER_EXPORTS:
        if name in ports:
            builder.ExportOutput(ports[name], name)
    loggers = add_loggers(builder, SIMULATION_LOG_TABLE, ports, scenario.simulation.log_period_s)
    return DiagramHandles(
        plant=plant, scene_graph=station.scene_graph, humanoid=station.humanoid, q0=station.q0,
        controller=controller, hand_force_sensor=station.hand_force_sensor,
        com_estimator=station.com_estimator, push=station.push,
        fall_monitor=station.fall_monitor, com_reference=parts.com_reference,
        station=station.diagram, walking_mpc=parts.walking_mpc, reach=parts.reach,
        footstep_vector=parts.footstep_vector, hand_planner=parts.hand_planner,
        hand_kinematics=station.hand_kinematics, loggers=loggers, kind="humanoid",
        fall_system=station.fall_monitor,
        fall_check_period_s=scenario.simulation.log_period_s,
    )


def _log_data(logger, context, size: int, times=None):
    log = logger.FindLog(context)
    data = log.data().T.copy()
    if times is not None and data.shape[0] != len(times):
        data = data[: len(times)]
    return log.sample_times().copy(), data.reshape(-1, size)


def run_loop(simulator, duration_s: float, period_s: float, fall_stop, *, walking_mpc=None,
             label: str = "", progress: bool = False):
    """The one run loop of both plants: runs ``simulator`` to ``duration_s`` or until
    ``fall_stop`` (a :class:`~drake_handmpc.stations.falls.FallStop` already set as its
    monitor) ends the run; returns ``(plans, wall_time_s, error)``.

    It advances tick by tick, to ``(k + 1/2) period_s`` (clipped to ``duration_s``; an
    MPC update at ``k period_s`` runs at the start of the step after AdvanceTo(k T), so
    half a period later the plan of ``k T`` is there), then to ``duration_s``. With
    ``walking_mpc`` (a WalkingMpcSystem in the simulator's diagram) ``plans`` holds its
    plan of every tick in time order; else None. ``error`` is the exception's type and
    message when the simulator raised (the run stops there), else None. ``progress``
    shows a tqdm bar (on stderr) in simulated seconds.
    """
    import time as wall_clock

    root = simulator.get_mutable_context()
    mpc_context = None if walking_mpc is None else walking_mpc.GetMyContextFromRoot(root)
    bar = None
    if progress:
        from drake_handmpc.running.run_folder import sim_progress

        bar = sim_progress(duration_s, label)
    plans, error = {}, None
    start = wall_clock.perf_counter()
    try:
        simulator.Initialize()
        ticks = int(math.floor(duration_s / period_s + 1e-9))
        for k in range(ticks + 1):
            simulator.AdvanceTo(min((k + 0.5) * period_s, duration_s))
            if mpc_context is not None:
                plan = walking_mpc.current_plan(mpc_context)
                plans[round(plan.start_time_s / period_s)] = plan
            if bar is not None:
                bar.update(root.get_time() - bar.n)
            if fall_stop.stopped:
                break
        if not fall_stop.stopped and root.get_time() < duration_s:
            simulator.AdvanceTo(duration_s)
            if bar is not None:
                bar.update(root.get_time() - bar.n)
    except RuntimeError as exc:
        error = f"{type(exc).__name__}: {exc}"
    finally:
        if bar is not None:
            bar.close()
    wall_time = wall_clock.perf_counter() - start
    return (None if mpc_context is None else [plans[key] for key in sorted(plans)],
            wall_time, error)


def simulate(scenario, progress: bool = False) -> SimulationLog:
    """Builds and runs the scenario, on either plant, for ``simulation.duration_s``;
    returns the log.

    No visualizer is attached. ``progress`` shows a tqdm bar (on stderr) in simulated
    seconds. The run (:func:`run_loop`) stops ``falls.FALL_STOP_MARGIN_S`` after a fall
    (:func:`drake_handmpc.stations.falls.stop_at_fall` on the station's fall signals: the
    humanoid's checked at every logged sample, so the log's first fallen sample is the
    monitor's; the reduced plant's latched flag after every step): ``fall_time_s`` and
    ``fall_reason`` say when and why, ``sim_time_s`` where the run ended. A run that the
    simulator aborts (e.g. a solver exception) returns the log up to that time with
    ``error`` set and ``fell`` true (``fall_reason`` "simulation_error"); it never raises
    for a failed physics step.
    """
    from pydrake.systems.analysis import Simulator

    from drake_handmpc.stations.falls import stop_at_fall

    scenario = scenario.validate()
    diagram, handles = build_diagram(scenario)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    if handles.kind == "lipm":
        from drake_handmpc.running.reduced_loop import configure_integrator

        configure_integrator(simulator)
    else:
        handles.plant.SetPositions(handles.plant.GetMyMutableContextFromRoot(root), handles.q0)
    fall_stop = stop_at_fall(simulator, handles.fall_system,
                             check_period_s=handles.fall_check_period_s)
    plans, wall_time, error = run_loop(
        simulator, scenario.simulation.duration_s, scenario.mpc.period_s, fall_stop,
        walking_mpc=handles.walking_mpc, label=scenario.name, progress=progress)
    sim_time = root.get_time()
    table = LOG_TABLES[handles.kind]
    sizes = {row.name: row.size for row in table}
    if handles.kind == "humanoid":
        plant = handles.plant
        sizes.update(state=plant.num_positions() + plant.num_velocities(),
                     actuation=plant.num_actuators())
    first = "state" if handles.kind == "humanoid" else "com"
    times, _ = _log_data(handles.loggers[first], root, sizes[first])
    count = len(times)

    def read(name, *, zeros: bool = True):
        size = sizes[name]
        logger = handles.loggers.get(name)
        if logger is None:
            return np.zeros((count, size)) if zeros else None
        data = _log_data(logger, root, size)[1]
        if data.shape[0] < count:  # a logger of a system that stopped early
            data = np.vstack([data, np.zeros((count - data.shape[0], size))])
        return data[:count]

    common = dict(
        scenario_name=scenario.name, task=scenario.task, plant=handles.kind, times_s=times,
        sim_time_s=float(sim_time), wall_time_s=float(wall_time),
        real_time_factor=float(sim_time / wall_time) if wall_time > 0 else float("nan"),
        error=error, **_plan_fields(plans), **_hand_planner_fields(handles, root))
    if handles.walking_mpc is not None:
        mpc_context = handles.walking_mpc.GetMyContextFromRoot(root)
        common["mpc_failures"] = int(handles.walking_mpc.failure_count(mpc_context))
        common["mpc_solves"] = int(handles.walking_mpc.solve_count(mpc_context))
    if handles.kind == "lipm":
        return _reduced_log(scenario, handles, root, fall_stop, read, common)
    return _humanoid_log(scenario, handles, root, read, common)


def _plan_fields(plans) -> dict:
    """The ``plan*`` fields of a log from the plans of every MPC tick (None: no MPC)."""
    if plans is None:
        return {}
    return {"plans": plans,
            "plan_times_s": np.array([p.start_time_s for p in plans]),
            "plan_slack": np.array([p.slack for p in plans]),
            "plan_failed": np.array([p.failed for p in plans]),
            "plan_softened": np.array([p.softened for p in plans]),
            "plan_out_of_reach": np.array([p.out_of_reach_polygon for p in plans]),
            "plan_solve_ms": np.array([p.solve_time_s * 1e3 for p in plans])}


def _hand_planner_fields(handles, root) -> dict:
    """The hand planner's counts at the end of the run (none without a hand planner)."""
    if handles.hand_planner is None:
        return {}
    state = handles.hand_planner.planner_state(handles.hand_planner.GetMyContextFromRoot(root))
    return {"hand_planner_miqp_solves": int(state.miqp_solves),
            "hand_planner_last_reason": str(state.last_reason) or None,
            "hand_planner_force_solves": int(state.force_solves),
            "hand_planner_force_infeasible": int(state.force_infeasible),
            "hand_planner_force_full_cone": int(state.force_full_cone),
            "max_slack_before_contact_m": float(state.max_slack_before_contact_m)}


def _rises(flags) -> np.ndarray:
    """(T,) how many times a boolean series has become true so far (a true first sample
    counts)."""
    flags = np.asarray(flags, dtype=bool)
    return np.cumsum(flags & ~np.concatenate([[False], flags[:-1]])).astype(float)


def _reduced_log(scenario, handles, root, fall_stop, read, common) -> SimulationLog:
    """The reduced run's log: the plant's own state says whether and why it fell, the
    monitor saw when."""
    from drake_handmpc.core.lipm import delta_zmp

    plant, robot = handles.plant, handles.robot
    fall_reason = plant.fall_reason(plant.GetMyContextFromRoot(root))
    fell = fall_reason is not None
    fields = {name: read(name, zeros=False) for name in (
        "push_force", "zmp", "foot_state", "fallen", "reach_delay_steps", "hand_force_desired",
        "hand_force_true", "palm_position", "hand_contact", "slip_count")}
    for name in ("hand_mode", "chosen_contact"):
        data = read(name, zeros=False)
        fields[name] = None if data is None else data[:, 0]
    com = read("com")
    if handles.hand is not None:
        com_xyz = np.column_stack([com[:, :2], np.full(len(com), robot.com_height_m)])
        fields["hand_zmp_shift"] = delta_zmp(
            robot.mass_kg, com_xyz, read("com_desired")[:, 6:8], fields["palm_position"],
            fields["hand_force_true"])
        fields["hand_touches"] = _rises(fields["hand_contact"][:, 0] > 0.5)
        fields["hand_slipping"] = _pyramid_slipping(
            fields["chosen_contact"], fields["hand_force_true"], scenario.contact_candidates())
    else:
        fields["hand_touches"] = None
    fall_time = fall_stop.fall_time_s
    if common["error"] and not fell:
        fell, fall_reason, fall_time = True, "simulation_error", common["sim_time_s"]
    return SimulationLog(
        **common, com=com, com_desired=read("com_desired"), fell=fell,
        fall_time_s=float(fall_time) if fell and fall_time is not None else NO_FALL,
        fall_reason=fall_reason, **fields)


def _pyramid_slipping(chosen, force_W, candidates) -> np.ndarray:
    """(T,) 1 where the reduced hand's force lies on its chosen candidate's friction
    pyramid (a tangential component at ``mu`` times the normal one): the hand cut it
    there, it slips."""
    index = np.round(np.asarray(chosen, dtype=float)).astype(int)
    slipping = np.zeros(index.size)
    for k in np.flatnonzero((index >= 0) & (index < len(candidates))):
        candidate = candidates[index[k]]
        surface = np.asarray(candidate.rotation, dtype=float).T @ force_W[k]
        slipping[k] = float(np.max(np.abs(surface[:2])) >= candidate.mu * surface[2] - 1e-6)
    return slipping


def _humanoid_log(scenario, handles, root, read, common) -> SimulationLog:
    """The humanoid run's log: the fall from the logged fall signals, kinematics (palm,
    soles) once per logged sample, the controller's counts."""
    from drake_handmpc.running.closed_loop import SLIP_SPEED_MPS
    from drake_handmpc.stations import humanoid
    from drake_handmpc.stations.falls import fall_reason, fell_from_log

    plant = handles.plant
    nq = plant.num_positions()
    times, sim_time, error = common["times_s"], common["sim_time_s"], common["error"]
    count = len(times)
    state = read("state")
    q, v = state[:, :nq], state[:, nq:]
    # Kinematics for the summaries, once per logged sample.
    plant_context = plant.CreateDefaultContext()
    hand = scenario.hand.side
    palm_frame = plant.GetFrameByName(f"{hand}_palm", handles.humanoid)
    sole_frames = [plant.GetFrameByName(f"{side}_sole", handles.humanoid)
                   for side in humanoid.SIDES]
    palm = np.zeros((count, 3))
    soles = np.zeros((count, 2, 3))
    for k in range(count):
        if not np.all(np.isfinite(q[k])):
            continue
        plant.SetPositions(plant_context, q[k])
        palm[k] = palm_frame.CalcPoseInWorld(plant_context).translation()
        for side, frame in enumerate(sole_frames):
            soles[k, side] = frame.CalcPoseInWorld(plant_context).translation()

    status = handles.controller.GetOutputPort("controller_status").Eval(
        handles.controller.GetMyContextFromRoot(root))
    fall_signals = read("fall_signals")
    fell, fall_time = fell_from_log(fall_signals[:, 0], fall_signals[:, 1], times)
    reason = None
    if fell:
        first = int(np.argmin(np.abs(times - fall_time)))
        reason = fall_reason(*fall_signals[first])
    if error:
        fell = True
        if fall_time is None:
            fall_time, reason = sim_time, "simulation_error"
    chosen_contact = (read("chosen_contact")[:, 0] if "chosen_contact" in handles.loggers
                      else np.zeros(0))
    hand_normal = np.full(3, np.nan)  # no surface targeted: absent, never a zero vector
    if handles.reach is not None:
        hand_normal = np.asarray(handles.reach.normal_W, dtype=float)
    elif np.any(chosen_contact >= 0):
        first = int(round(chosen_contact[chosen_contact >= 0][0]))
        candidates = scenario.contact_candidates()
        if 0 <= first < len(candidates):
            hand_normal = np.asarray(candidates[first].normal, dtype=float)
    slip_speed = read("hand_slip_speed")[:, 0]
    clearance = handles.controller.clearance_ticks(
        handles.controller.GetMyContextFromRoot(root))
    if handles.walking_mpc is None:
        common["mpc_failures"] = 0
    return SimulationLog(
        **common, q=q, v=v,
        com=read("com"), com_desired=read("com_desired"), push_force=read("push_force"),
        hand_force_measured=read("hand_force_measured"),
        hand_force_true=read("hand_force_true"),
        hand_force_desired=read("hand_force_desired"),
        hand_mode=read("hand_mode")[:, 0], hand_target=read("hand_target"),
        palm_position=palm, sole_positions=soles,
        actuation=read("actuation"), fall_signals=fall_signals,
        footstep=read("footstep"), hand_normal=hand_normal,
        qp_solves=int(status.solve_count), qp_failures=int(status.failure_count),
        gravity_fallbacks=int(status.gravity_fallback_count),
        qp_first_failure_time_s=status.first_failure_time_s,
        fell=bool(fell), fall_time_s=float(fall_time) if fall_time is not None else NO_FALL,
        fall_reason=reason,
        torque_limits_nm=np.asarray(handles.controller.torque_limits, dtype=float),
        chosen_contact=chosen_contact,
        hand_slip_speed=slip_speed,
        hand_slipping=(slip_speed > SLIP_SPEED_MPS).astype(float),
        hand_touches=read("hand_touches")[:, 0],
        contact_phase=(read("contact_phase") if "contact_phase" in handles.loggers
                       else np.zeros((0, 2))),
        hand_feedback_clipped_ticks=handles.controller.feedback_clipped_ticks(
            handles.controller.GetMyContextFromRoot(root)),
        arm_clearance_ticks=clearance[0], arm_clearance_dropped_ticks=clearance[1],
        position_names=np.array(plant.GetPositionNames(add_model_instance_prefix=False),
                                dtype=str),
        velocity_names=np.array(plant.GetVelocityNames(add_model_instance_prefix=False),
                                dtype=str),
        actuator_names=np.array(plant.GetActuatorNames(add_model_instance_prefix=False),
                                dtype=str),
    )
