"""Simulating a scenario: its diagram (a station, the controller, the task's commander,
loggers from a table), the simulator run, and the log of numpy arrays.

:func:`populate_diagram` adds to a caller's builder the humanoid station of the scenario
(:mod:`drake_handmpc.stations.station`), the whole-body controller and the commander of the
scenario's task (:mod:`drake_handmpc.running.commanders`), and one logger per row of
``SIMULATION_LOG_TABLE`` whose port the diagram has. :func:`build_diagram` builds it;
:func:`simulate` runs it and returns a :class:`SimulationLog`. No visualizer is ever
added.
"""

# No `from __future__ import annotations`: SimulationLog.load_npz reads the field types.
import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_handmpc.running.stacks import LoggedSignal, add_loggers


@dataclass
class DiagramHandles:
    """The systems inside a scenario diagram, for reading their outputs and contexts.

    ``loggers`` maps a signal name (the keys of :class:`SimulationLog` arrays) to its
    VectorLogSink. Entries that a task does not use are None.
    """

    plant: typing.Any
    scene_graph: typing.Any
    humanoid: typing.Any  # ModelInstanceIndex
    q0: np.ndarray
    controller: typing.Any
    hand_force_sensor: typing.Any
    com_estimator: typing.Any
    push: typing.Any
    fall_monitor: typing.Any
    com_reference: typing.Any
    station: typing.Any = None
    walking_mpc: typing.Any = None
    reach: typing.Any = None
    footstep_vector: typing.Any = None
    hand_planner: typing.Any = None
    hand_kinematics: typing.Any = None
    loggers: dict = field(default_factory=dict)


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
)
"""What a scenario run logs: (log name, named port, size; 0: sized by the plant). A row
whose port the diagram lacks (no footstep plan when standing, no hand command when
walking) is not logged; :class:`SimulationLog` gives it zeros."""

OUTER_EXPORTS = ("robot_state", "com_state", "com_desired", "hand_force_measured",
                 "hand_force_true", "actuation", "controller_status", "contact_results",
                 "body_poses", "fall_signals", "query_object", "walking_plan", "footstep_plan",
                 "zmp_slack", "planner_status")
"""The output ports a scenario diagram exports, by name, when it has them."""


def build_diagram(scenario):
    """Builds the scenario's Diagram; returns ``(diagram, DiagramHandles)``.

    Exported ports (``OUTER_EXPORTS``): outputs ``robot_state`` (plant state),
    ``com_state`` (6), ``com_desired`` (9), ``hand_force_measured`` (3),
    ``hand_force_true`` (3), ``actuation`` (31), ``controller_status``,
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

    The humanoid station (``handles.station``, a Diagram with named ports, see
    :mod:`drake_handmpc.stations.station`), the whole-body controller and the commander of
    ``scenario.task``. Loggers come from
    ``SIMULATION_LOG_TABLE``; the exported ports are those listed in :func:`build_diagram`.
    """
    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.running.commanders import commander_for
    from drake_handmpc.running.stacks import add_whole_body_controller
    from drake_handmpc.stations.station import make_humanoid_station

    scenario = scenario.validate()
    if scenario.plant != "humanoid":
        raise ConfigError(f"scenario {scenario.name!r} has plant={scenario.plant!r}: this "
                          "diagram is the humanoid's (the reduced model runs through "
                          "drake_handmpc.running.reduced_loop: lipm-push, lipm-walk)")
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
        connect_hand_force=not commander.needs_hand_interface)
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
        hand_kinematics=station.hand_kinematics, loggers=loggers,
    )


NO_FALL = float("nan")
"""``SimulationLog.fall_time_s`` of a run without a fall (an npz holds no None)."""


@dataclass
class SimulationLog:
    """What one run recorded, sampled every ``simulation.log_period_s`` (T samples).

    Arrays: ``times_s`` (T,) s; ``q`` (T, nq) and ``v`` (T, nv) plant positions (rad, m)
    and velocities; ``com`` (T, 6) CoM position (m) and velocity (m/s); ``com_desired``
    (T, 9) position, velocity, acceleration; ``hand_force_measured``, ``hand_force_true``,
    ``hand_force_desired`` (T, 3) N, world, ON the robot; ``hand_mode`` (T,);
    ``hand_target`` (T, 3) m; ``palm_position`` (T, 3) m; ``sole_positions`` (T, 2, 3) m
    (left, right); ``actuation`` (T, na) N m; ``fall_signals`` (T, 2) pelvis height (m)
    and forbidden-contact flag; ``footstep`` (T, 8) the MPC footstep plan (see
    ``walking.system.FOOTSTEP_VECTOR_SIZE``; zeros when not walking);
    ``hand_normal`` (3,) the unit normal of the surface the hand was sent to (the reach
    target's, or the first candidate the hand planner chose), NaN when there was none.
    Scalars: wall time, real-time factor, QP and MPC failure counts, the fall verdict.
    """

    scenario_name: str
    task: str
    times_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    com: np.ndarray
    com_desired: np.ndarray
    hand_force_measured: np.ndarray
    hand_force_true: np.ndarray
    hand_force_desired: np.ndarray
    hand_mode: np.ndarray
    hand_target: np.ndarray
    palm_position: np.ndarray
    sole_positions: np.ndarray
    actuation: np.ndarray
    fall_signals: np.ndarray
    footstep: np.ndarray
    hand_normal: np.ndarray
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    qp_solves: int
    qp_failures: int
    gravity_fallbacks: int
    mpc_failures: int
    fell: bool
    # The fall time in seconds; NO_FALL (NaN) when the robot did not fall (summaries: null).
    fall_time_s: float
    # What stopped the simulator (the exception's type and message); None when nothing did.
    error: str | None = None
    # Why it fell (falls.FALL_REASONS); None for no fall.
    fall_reason: str | None = None
    # (T,) the hand planner's chosen candidate index (-1: none); empty without a planner.
    chosen_contact: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # (T,) largest slip speed of the hand's point contacts, m/s (contact results).
    hand_slip_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # (T,) the hand's touches so far, counted by the wrist sensor from the true force at
    # every control tick; (T, 2) the hand contact phase [phase, commanded normal force N]
    # (empty without a hand planner).
    hand_touches: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact_phase: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    # Controller ticks whose "feedback" hand torque took the actuation past its limits.
    hand_feedback_clipped_ticks: int = field(default_factory=int)
    # max |S| over the walking plans the hand planner read before its first contact, m
    # (the whole run without contact); NaN without a hand planner.
    max_slack_before_contact_m: float = float("nan")
    # Stage-1 plans that needed the softened retry, and the start time of the first, s
    # (NaN: none).
    mpc_softened_plans: int = field(default_factory=int)
    mpc_first_softened_s: float = field(default_factory=lambda: float("nan"))
    # The hand planner's MIQP runs and why its last one chose nothing (None when it chose).
    hand_planner_miqp_solves: int = field(default_factory=int)
    hand_planner_last_reason: str | None = None
    # (na,) the controller's torque limit of each actuator (actuation's columns), N m.
    torque_limits_nm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # Names of the columns of q (nq,), v (nv,) and actuation (na,), as the plant gives them.
    position_names: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    velocity_names: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    actuator_names: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))

    def until_fall(self) -> "SimulationLog":
        """The log up to the fall time (itself when the robot did not fall): what summaries,
        metrics and figures are computed from. The run goes on ``FALL_STOP_MARGIN_S`` past
        the fall; ``log.npz`` keeps that too."""
        if not self.fell or not np.isfinite(self.fall_time_s):
            return self
        keep = np.asarray(self.times_s) <= self.fall_time_s + 1e-9
        count = len(keep)
        values = {}
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == count:
                value = value[keep]
            values[item.name] = value
        return SimulationLog(**values)

    def save_npz(self, path) -> Path:
        """Writes every field into one compressed ``.npz`` file; returns its path. A field
        that is None (``fall_reason`` without a fall, ``error`` without one) is left out:
        absent, never an empty-string sentinel."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = {item.name: np.asarray(getattr(self, item.name))
                for item in dataclasses.fields(self) if getattr(self, item.name) is not None}
        # The planner's port says "no candidate" with -1; the file says it with NaN.
        data["chosen_contact"] = index_signal_for_file(data["chosen_contact"])
        # What each array is: the per-sample signals (first axis: times_s) by name.
        count = len(self.times_s)
        data["signal_names"] = np.array(
            [name for name, value in data.items()
             if value.ndim >= 1 and len(value) == count and name != "times_s"], dtype=str)
        np.savez_compressed(path, **data)
        return path

    @staticmethod
    def load_npz(path) -> "SimulationLog":
        """Reads a file written by :meth:`save_npz`."""
        with np.load(path, allow_pickle=False) as data:
            values = {}
            for item in dataclasses.fields(SimulationLog):
                if item.name not in data and (item.default_factory is not dataclasses.MISSING
                                              or item.default is not dataclasses.MISSING):
                    continue  # absent (None), or written before the field existed: default
                value = data[item.name]
                if item.type in (str, "str", str | None, "str | None"):
                    value = str(value)
                elif item.type in (float, "float"):
                    value = float(value)
                elif item.type in (int, "int"):
                    value = int(value)
                elif item.type in (bool, "bool"):
                    value = bool(value)
                values[item.name] = value
        if "chosen_contact" in values:
            values["chosen_contact"] = index_signal_from_file(values["chosen_contact"])
        return SimulationLog(**values)


def index_signal_for_file(values) -> np.ndarray:
    """A logged candidate index as ``log.npz`` stores it: float, NaN where no candidate
    was chosen (the planner's ``chosen_contact`` port uses -1 there)."""
    values = np.asarray(values, dtype=float).copy()
    values[values < 0] = np.nan
    return values


def index_signal_from_file(values) -> np.ndarray:
    """The inverse of :func:`index_signal_for_file` (NaN back to the port's -1)."""
    values = np.asarray(values, dtype=float).copy()
    values[~np.isfinite(values)] = -1.0
    return values


def _log_data(logger, context, size: int, times=None):
    log = logger.FindLog(context)
    data = log.data().T.copy()
    if times is not None and data.shape[0] != len(times):
        data = data[: len(times)]
    return log.sample_times().copy(), data.reshape(-1, size)


def simulate(scenario, progress: bool = False) -> SimulationLog:
    """Builds and runs the scenario for ``simulation.duration_s``; returns the log.

    No visualizer is attached. ``progress`` shows a tqdm bar (on stderr) in simulated
    seconds. The run stops ``falls.FALL_STOP_MARGIN_S`` after a fall
    (:class:`drake_handmpc.stations.falls.FallStop`, checked at every logged sample, so the log's
    first fallen sample is the monitor's): ``fall_time_s`` and ``fall_reason`` say when
    and why, ``sim_time_s`` where the run ended. A run that the simulator aborts (e.g. a
    solver exception) returns the log up to that time with ``error`` set and ``fell``
    true (``fall_reason`` "simulation_error"); it never raises for a failed physics step.
    """
    import time as wall_clock

    from pydrake.systems.analysis import Simulator

    from drake_handmpc.stations import humanoid
    from drake_handmpc.stations.falls import FallStop, fall_reason, fell_from_log

    diagram, handles = build_diagram(scenario)
    plant = handles.plant
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), handles.q0)
    fall_port = handles.fall_monitor.get_fall_signals_output_port()
    fall_context = handles.fall_monitor.GetMyContextFromRoot(root)

    def fallen(_root) -> bool:
        height, flag = fall_port.Eval(fall_context)
        return bool(fall_reason(height, flag))

    fall_stop = FallStop(fallen, diagram, check_period_s=scenario.simulation.log_period_s)
    simulator.set_monitor(fall_stop)
    duration = scenario.simulation.duration_s
    chunk = 0.1
    error = None
    bar = None
    if progress:
        from drake_handmpc.running.run_folder import sim_progress

        bar = sim_progress(duration, scenario.name)
    start = wall_clock.perf_counter()
    try:
        simulator.Initialize()
        t = 0.0
        while t < duration - 1e-12 and not fall_stop.stopped:
            t = min(t + chunk, duration)
            simulator.AdvanceTo(t)
            if bar is not None:
                bar.update(root.get_time() - bar.n)
    except RuntimeError as exc:
        error = f"{type(exc).__name__}: {exc}"
    finally:
        if bar is not None:
            bar.close()
    wall_time = wall_clock.perf_counter() - start
    sim_time = root.get_time()

    nq, nv = plant.num_positions(), plant.num_velocities()
    sizes = {row.name: row.size for row in SIMULATION_LOG_TABLE}
    sizes.update(state=nq + nv, actuation=plant.num_actuators())
    times, state = _log_data(handles.loggers["state"], root, sizes["state"])
    count = len(times)

    def read(name):
        size = sizes[name]
        logger = handles.loggers.get(name)
        if logger is None:
            return np.zeros((count, size))
        data = _log_data(logger, root, size)[1]
        if data.shape[0] < count:  # a logger of a system that stopped early
            data = np.vstack([data, np.zeros((count - data.shape[0], size))])
        return data[:count]

    q, v = state[:, :nq], state[:, nq:]
    # Kinematics for the summaries, once per logged sample.
    plant_context = plant.CreateDefaultContext()
    hand = scenario.whole_body.hand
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
    mpc_failures = 0
    if handles.walking_mpc is not None:
        mpc_failures = handles.walking_mpc.failure_count(
            handles.walking_mpc.GetMyContextFromRoot(root))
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
    max_slack_before_contact = float("nan")
    miqp_solves, last_reason = 0, ""
    if handles.hand_planner is not None:
        planner_state = handles.hand_planner.planner_state(
            handles.hand_planner.GetMyContextFromRoot(root))
        max_slack_before_contact = planner_state.max_slack_before_contact_m
        miqp_solves, last_reason = planner_state.miqp_solves, planner_state.last_reason
    softened, first_softened = 0, None
    if handles.walking_mpc is not None and hasattr(handles.walking_mpc, "softened_count"):
        mpc_context = handles.walking_mpc.GetMyContextFromRoot(root)
        softened = handles.walking_mpc.softened_count(mpc_context)
        first_softened = handles.walking_mpc.first_softened_time_s(mpc_context)
    return SimulationLog(
        scenario_name=scenario.name, task=scenario.task, times_s=times, q=q, v=v,
        com=read("com"), com_desired=read("com_desired"),
        hand_force_measured=read("hand_force_measured"),
        hand_force_true=read("hand_force_true"),
        hand_force_desired=read("hand_force_desired"),
        hand_mode=read("hand_mode")[:, 0], hand_target=read("hand_target"),
        palm_position=palm, sole_positions=soles,
        actuation=read("actuation"), fall_signals=fall_signals,
        footstep=read("footstep"), hand_normal=hand_normal,
        sim_time_s=float(sim_time), wall_time_s=float(wall_time),
        real_time_factor=float(sim_time / wall_time) if wall_time > 0 else float("nan"),
        qp_solves=int(status.solve_count), qp_failures=int(status.failure_count),
        gravity_fallbacks=int(status.gravity_fallback_count), mpc_failures=int(mpc_failures),
        fell=bool(fell), fall_time_s=float(fall_time) if fall_time is not None else NO_FALL,
        fall_reason=reason, error=error, max_slack_before_contact_m=max_slack_before_contact,
        mpc_softened_plans=int(softened),
        mpc_first_softened_s=float("nan") if first_softened is None else float(first_softened),
        hand_planner_miqp_solves=int(miqp_solves),
        hand_planner_last_reason=str(last_reason) or None,
        torque_limits_nm=np.asarray(handles.controller.torque_limits, dtype=float),
        chosen_contact=chosen_contact,
        hand_slip_speed=read("hand_slip_speed")[:, 0],
        hand_touches=read("hand_touches")[:, 0],
        contact_phase=(read("contact_phase") if "contact_phase" in handles.loggers
                       else np.zeros((0, 2))),
        hand_feedback_clipped_ticks=handles.controller.feedback_clipped_ticks(
            handles.controller.GetMyContextFromRoot(root)),
        position_names=np.array(plant.GetPositionNames(add_model_instance_prefix=False),
                                dtype=str),
        velocity_names=np.array(plant.GetVelocityNames(add_model_instance_prefix=False),
                                dtype=str),
        actuator_names=np.array(plant.GetActuatorNames(add_model_instance_prefix=False),
                                dtype=str),
    )
