"""The reduced closed loop: the Stage-1 MPC on the LIPM plant, with a wall, a push and
the hand planner, as package code a user can build on.

:func:`add_lipm_walk` adds ``WalkingMpcSystem`` + ``LipmPlant`` + the push (and N_D)
sources to a caller's ``DiagramBuilder``; :func:`build_lipm_push_diagram` adds the
``HandContactPlannerSystem`` and the ``ReducedHand`` (a kinematic hand on a
friction-limited wall) next to the surroundings: a :class:`WallSetup` (the reduced model's
y-plane wall) or any :class:`~drake_handmpc.environment.Environment` of typed surfaces
(``scenario.environment()``), which give the candidates and the footstep and body
half-planes; :func:`run_lipm_push` simulates it and returns the log, the summary and every
MPC plan. ``drake-handmpc lipm-walk``
and ``drake-handmpc lipm-push`` are built on these.

A fall is the :class:`~drake_handmpc.systems.lipm_plant.LipmPlant` criterion: the
capture point more than 0.5 m outside the region of LIPM ZMPs the feet and the applied
hand force can give (so leaning on the wall through the hand is not a fall), or the
CoM closer than ``WallSetup.body_clearance_m`` (0.25 m) to the wall face (the trunk
touches it). :func:`run_lipm_push` stops at the fall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drake_handmpc.config import GaitConfig, MpcConfig, PushConfig, RobotConfig
from drake_handmpc.contact_planner import ContactPlannerConfig
from drake_handmpc.contacts import ContactCandidate, rotation_from_normal
from drake_handmpc.environment.surface import FOOT_CLEARANCE_M
from drake_handmpc.errors import ConfigError
from drake_handmpc.stacks import HandStack
from drake_handmpc.station import SHOULDER_OFFSET_W, ReducedHandConfig
from drake_handmpc.validation import require_finite_array, require_positive
from drake_handmpc.walking.plan import Footholds, NoStepHalfPlane

LOG_PERIOD_S = 0.005
"""Sampling period of the reduced model's logged signals (lipm-walk, lipm-push), s."""
INTEGRATOR_MAX_STEP_S = 0.01
"""Largest step of the reduced loop's integrator (Drake's default RK3 with error
control), s: a tenth of the default MPC period (0.1 s)."""
INTEGRATOR_TARGET_ACCURACY = 1e-5
"""The reduced loop's integrator target accuracy (Drake's relative error measure)."""


@dataclass
class LipmWalkHandles:
    """The systems :func:`add_lipm_walk` added (all inside one builder): the reduced
    station (``station``, a Diagram with named ports; ``plant`` and ``push_source`` are
    inside it) and the walking stack."""

    walking_mpc: object
    plant: object
    reach_delay_source: object
    push_source: object
    loggers: dict = field(default_factory=dict)
    station: object = None
    stack: object = None


def push_force_trajectory(push: PushConfig, end_time_s: float):
    """A zero-order-hold PiecewisePolynomial (3,) of the push force, N in world."""
    from pydrake.trajectories import PiecewisePolynomial

    push.validate()
    force = np.asarray(push.force_vector(), dtype=float)
    start, stop = push.start_s, push.start_s + push.duration_s
    end = max(end_time_s, stop) + 1.0
    if push.force_n == 0.0 or push.duration_s == 0.0:
        return PiecewisePolynomial.ZeroOrderHold([0.0, end], np.zeros((3, 2)))
    breaks = [0.0, start, stop, end] if start > 0.0 else [0.0, stop, end]
    values = ([np.zeros(3), force, np.zeros(3), np.zeros(3)] if start > 0.0
              else [force, np.zeros(3), np.zeros(3)])
    return PiecewisePolynomial.ZeroOrderHold(breaks, np.column_stack(values))


def add_lipm_walk(
    builder,
    robot: RobotConfig | None = None,
    gait: GaitConfig | None = None,
    mpc: MpcConfig | None = None,
    push: PushConfig | None = None,
    velocity_xy=(0.0, 0.0),
    no_step_half_planes: tuple[NoStepHalfPlane, ...] | list[NoStepHalfPlane] = (),
    reach_delay_steps: int = 4,
    duration_s: float = 10.0,
    body_half_planes: tuple[NoStepHalfPlane, ...] | list[NoStepHalfPlane] = (),
    hand: HandStack | None = None,
    reduced_hand: ReducedHandConfig | None = None,
    shoulder_offset_W=SHOULDER_OFFSET_W,
) -> LipmWalkHandles:
    """Adds the reduced station (``LipmPlant`` + the push) and the walking stack
    (``WalkingMpcSystem``, with ``hand`` the hand planner) to ``builder``.

    Connections: station ``com_state`` -> MPC ``com_state``; MPC ``com_desired``
    and ``footstep_plan`` -> station; a constant N_D -> MPC ``reach_delay_steps``
    (unless a hand planner drives it). Without a
    hand the station's ``hand_force`` and ``hand_point`` stay free (zero hand force)
    for the caller.

    Args:
        builder: a pydrake DiagramBuilder.
        robot, gait, mpc, push: configuration (validated).
        velocity_xy: (2,) commanded CoM velocity, m/s.
        no_step_half_planes: footstep centres p satisfy ``n . p >= d``.
        reach_delay_steps: N_D (steps), constant.
        duration_s: planned simulated time, s (sizes the push trajectory).
        body_half_planes: the plant's CoM keep-out half-planes (a wall the
            trunk must not touch; see :class:`LipmPlant`).
        hand, reduced_hand: the hand planner and the station's kinematic hand
            (both or neither).
        shoulder_offset_W: (3,) the hand's shoulder relative to the CoM, world, m.
    """
    from drake_handmpc.stacks import add_walking_stack
    from drake_handmpc.station import make_reduced_station
    from drake_handmpc.walking.system import WalkingMpcSystem

    robot = robot or RobotConfig()
    gait = gait or GaitConfig()
    mpc = mpc or MpcConfig()
    push = push or PushConfig()
    push.validate("push")
    require_positive("duration_s", duration_s)
    velocity = require_finite_array("velocity_xy", velocity_xy, (2,))
    if (hand is None) != (reduced_hand is None):
        raise ConfigError("add_lipm_walk: pass hand and reduced_hand together (or neither)")
    mpc_system = WalkingMpcSystem.from_config(
        robot=robot, gait=gait, mpc=mpc, no_step_half_planes=no_step_half_planes,
        reference_velocity_xy=velocity, body_half_planes=body_half_planes,
    )
    footholds: Footholds = mpc_system.mpc.initial_footholds()
    station = make_reduced_station(
        robot, footholds, mpc_period_s=mpc.period_s,
        push_trajectory=push_force_trajectory(push, duration_s),
        body_half_planes=body_half_planes, hand=reduced_hand,
        shoulder_offset_W=shoulder_offset_W)
    builder.AddSystem(station.diagram)
    stack = add_walking_stack(
        builder, station.diagram, mpc_system, robot=robot, mpc=mpc, hand=hand,
        reach_delay_steps=reach_delay_steps)
    return LipmWalkHandles(walking_mpc=stack.walking_mpc, plant=station.plant,
                           reach_delay_source=stack.reach_delay_source,
                           push_source=station.push_source, station=station, stack=stack)


def add_reduced_scenario(builder, scenario, body_clearance_m: float = 0.25) -> LipmWalkHandles:
    """The humanoid scenario's walking and hand stack on the reduced plant: the same
    ``add_walking_stack`` with the scenario's robot (read from the humanoid plant when
    ``robot_from_plant``), gait, MPC, push, hand planner and wall candidates; the wall's
    no-step half-plane keeps the feet off it and one ``body_clearance_m`` from its face
    keeps the CoM off it. The hand's shoulder is on the scenario's hand side. Walks at
    ``walk_velocity_mps`` for ``simulation.duration_s``."""
    from drake_handmpc.scenario import wall_no_step_half_planes

    scenario = scenario.validate()
    robot = scenario.robot
    if scenario.robot_from_plant:
        from pydrake.systems.framework import DiagramBuilder

        from drake_handmpc.humanoid import lipm_model
        from drake_handmpc.station import add_scenario_plant

        plant, scene_graph, instance, q0 = add_scenario_plant(DiagramBuilder(), scenario)
        robot = lipm_model(plant, scene_graph, instance, q0)
    hand = None
    reduced_hand = None
    if scenario.task == "demo":
        candidates = scenario.contact_candidates()
        hand = HandStack(candidates=candidates, planner=scenario.contact_planner,
                         system=scenario.hand_planner, enabled=scenario.hand_enabled)
        reduced_hand = ReducedHandConfig(hand_speed=scenario.contact_planner.hand_speed,
                                         arm_length=scenario.contact_planner.arm_length)
    side = 1.0 if scenario.whole_body.hand == "left" else -1.0
    shoulder = np.array(SHOULDER_OFFSET_W) * np.array([1.0, side, 1.0])
    return add_lipm_walk(
        builder, robot=robot, gait=scenario.gait, mpc=scenario.mpc, push=scenario.push,
        velocity_xy=scenario.walk_velocity_mps,
        no_step_half_planes=wall_no_step_half_planes(scenario),
        body_half_planes=wall_no_step_half_planes(scenario, body_clearance_m),
        reach_delay_steps=0, duration_s=scenario.simulation.duration_s, hand=hand,
        reduced_hand=reduced_hand, shoulder_offset_W=shoulder)


def logged_signals(loggers: dict, root_context) -> dict:
    """``{"times_s": (T,), name: (T, n)}`` from named VectorLogSinks sampled at one period."""
    log = {}
    for name, logger in loggers.items():
        data = logger.FindLog(root_context)
        log["times_s"] = data.sample_times().copy()
        log[name] = data.data().T.copy()
    return log



@dataclass
class WallSetup:
    """A wall parallel to the x axis on the robot's left, for the reduced model (no plant
    geometry; it yields what the planners read, as an environment does).

    Attributes:
        wall_y_m: the wall face is the plane y = wall_y_m (m).
        foot_clearance_m: footstep centres keep y <= wall_y - clearance (m).
        body_clearance_m: the trunk touches the wall when the CoM is closer than
            this to the face (m): the shoulder sits 0.18 m beside the CoM
            (``SHOULDER_OFFSET_W``) and the upper arm adds ~0.07 m. The reduced
            model counts that as a fall (``LipmPlant.body_half_planes``).
        candidates: contact candidates on the face (normal -y, toward the robot).
    """

    wall_y_m: float = 0.75
    foot_clearance_m: float = FOOT_CLEARANCE_M
    body_clearance_m: float = 0.25
    candidates: list = field(default_factory=list)

    def contact_candidates(self) -> list:
        """The candidates on the face."""
        return list(self.candidates)

    def no_step_half_planes(self) -> list:
        return [self.half_plane()]

    def body_half_planes(self) -> list:
        return [self.body_half_plane()]

    def half_plane(self) -> NoStepHalfPlane:
        # -y >= -(wall_y - clearance)  <=>  y <= wall_y - clearance
        return NoStepHalfPlane(normal_xy=(0.0, -1.0),
                               offset_m=-(self.wall_y_m - self.foot_clearance_m))

    def body_half_plane(self) -> NoStepHalfPlane:
        """The CoM keeps y <= wall_y - body_clearance."""
        return NoStepHalfPlane(normal_xy=(0.0, -1.0),
                               offset_m=-(self.wall_y_m - self.body_clearance_m))


def default_wall(wall_y_m: float = 0.75, mu: float = 1.0, max_normal_force: float = 300.0,
                 heights=(0.9, 1.1, 1.3), xs=(-0.3, 0.0, 0.3)) -> WallSetup:
    """The default wall: a grid of candidates on the face y = ``wall_y_m``."""
    rotation = rotation_from_normal((0.0, -1.0, 0.0))
    candidates = [
        ContactCandidate((x, wall_y_m, z), rotation, mu, max_normal_force, f"x{x:+.1f}_z{z:.1f}")
        for z in heights for x in xs
    ]
    return WallSetup(wall_y_m=wall_y_m, candidates=candidates)


DEFAULT_PUSH_FORCE_N = 135.0
"""The default push toward the wall, N (over ``DEFAULT_PUSH_DURATION_S``)."""
DEFAULT_PUSH_START_S = 1.7
"""Push onset, s: 0.7 s into the first single support, on the left (wall-side) foot."""
DEFAULT_PUSH_DURATION_S = 0.1
"""Push length, s."""


def default_push(force_n: float = DEFAULT_PUSH_FORCE_N) -> PushConfig:
    """The default push: toward the wall (+y) at ``DEFAULT_PUSH_START_S``."""
    return PushConfig(force_n=force_n, start_s=DEFAULT_PUSH_START_S,
                      duration_s=DEFAULT_PUSH_DURATION_S, direction=[0.0, 1.0]).validate("push")


def default_planner_config(**overrides) -> ContactPlannerConfig:
    """The hand planner settings ``lipm-push`` uses: ContactPlannerConfig's defaults (the
    same trigger and release thresholds as the humanoid) with ``overrides``."""
    return ContactPlannerConfig(**overrides).validate()


LIPM_PUSH_LOGGED = ("com_state", "zmp", "foot_state", "fallen", "com_desired", "push_force",
                    "hand_mode", "chosen_contact", "reach_delay_steps", "hand_force_desired",
                    "hand_force", "hand_position", "hand_contact", "slip_count")
"""The signals ``lipm-push`` logs every ``LOG_PERIOD_S``, by port name."""


@dataclass
class LipmPushHandles:
    walk: object
    planner: object
    hand: object
    loggers: dict = field(default_factory=dict)


def build_lipm_push_diagram(wall, push: PushConfig, *, hand_enabled: bool = True,
                            robot: RobotConfig | None = None, gait: GaitConfig | None = None,
                            mpc: MpcConfig | None = None,
                            planner: ContactPlannerConfig | None = None,
                            duration_s: float = 6.0, force_time_constant: float = 0.02):
    """The reduced closed loop with the hand planner; returns (diagram, handles).

    ``wall``: the surroundings, a :class:`WallSetup` or an
    :class:`~drake_handmpc.environment.Environment` (anything with
    ``contact_candidates()``, ``no_step_half_planes()`` and ``body_half_planes()``).
    """
    from pydrake.systems.framework import DiagramBuilder

    from drake_handmpc.stacks import LoggedSignal, add_loggers

    robot = robot or RobotConfig()
    mpc = mpc or MpcConfig()
    planner_config = (planner or default_planner_config()).validate()
    builder = DiagramBuilder()
    walk = add_lipm_walk(
        builder, robot=robot, gait=gait, mpc=mpc, push=push,
        no_step_half_planes=wall.no_step_half_planes(), duration_s=duration_s,
        body_half_planes=wall.body_half_planes(),
        hand=HandStack(candidates=wall.contact_candidates(), planner=planner_config,
                       enabled=hand_enabled),
        reduced_hand=ReducedHandConfig(hand_speed=planner_config.hand_speed,
                                       arm_length=planner_config.arm_length,
                                       force_time_constant=force_time_constant))
    station, stack = walk.station.diagram, walk.stack
    ports = {station.get_output_port(i).get_name(): station.get_output_port(i)
             for i in range(station.num_output_ports())}
    ports["com_desired"] = stack.walking_mpc.get_com_desired_output_port()
    ports["reach_delay_steps"] = stack.hand_planner.get_reach_delay_steps_output_port()
    for name in ("hand_mode", "chosen_contact", "hand_force_desired"):
        ports[name] = stack.command_vectors.GetOutputPort(name)
    table = [LoggedSignal(name, name, 0) for name in LIPM_PUSH_LOGGED]
    handles = LipmPushHandles(walk=walk, planner=stack.hand_planner, hand=walk.station.hand,
                              loggers=add_loggers(builder, table, ports, LOG_PERIOD_S))
    return builder.Build(), handles


def run_lipm_push(wall=None, push: PushConfig | None = None, *,
                  hand_enabled: bool = True, duration_s: float = 6.0,
                  robot: RobotConfig | None = None, mpc: MpcConfig | None = None,
                  planner: ContactPlannerConfig | None = None, progress: bool = False) -> dict:
    """Simulates the reduced closed loop; returns ``{"summary", "log", "plans"}``.

    ``wall``: the surroundings (see :func:`build_lipm_push_diagram`; default
    :func:`default_wall`).

    The run ends at ``duration_s`` or ``falls.FALL_STOP_MARGIN_S`` after the plant's fall
    flag rises (past a fall the reduced model has no meaning: it would lean through the
    wall); the summary is computed up to the fall time.
    ``plans`` holds the walking plan of every MPC tick; ``log`` the signals
    sampled every ``LOG_PERIOD_S`` plus ``hand_zmp_shift`` (the Delta Z the
    applied hand force gives through eq. 7), ``plan_times_s`` and ``plan_slack``.
    """

    from pydrake.systems.analysis import Simulator

    from drake_handmpc.lipm import delta_zmp
    from drake_handmpc.run_folder import cut_log_at

    wall = wall or default_wall()
    push = (push or default_push()).validate("push")
    robot = (robot or RobotConfig()).validate()
    mpc = (mpc or MpcConfig()).validate()
    planner = (planner or default_planner_config()).validate()
    require_positive("duration_s", duration_s)
    diagram, handles = build_lipm_push_diagram(
        wall, push, hand_enabled=hand_enabled, robot=robot, mpc=mpc, planner=planner,
        duration_s=duration_s)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant = handles.walk.plant
    plant_context = plant.GetMyContextFromRoot(root)
    mpc_system = handles.walk.walking_mpc
    mpc_context = mpc_system.GetMyContextFromRoot(root)
    plan_list, fall_stop, wall_time = simulate_collecting_plans(
        simulator, plant, mpc_system, duration_s, mpc.period_s, label="lipm-push",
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
    summary = _summary(cut_log_at(log, fall_time), judged_plans, handles, root, wall, push,
                       hand_enabled, fall_reason, fall_time, mpc_system.failure_count(mpc_context))
    summary["sim_time_s"] = float(root.get_time())
    summary["wall_time_s"] = float(wall_time)
    from drake_handmpc.closed_loop import stage1_keys

    contact_time = summary["contact_time_s"]
    window = [p for p in judged_plans if p.start_time_s >= push.start_s - 1e-9
              and (contact_time is None or p.start_time_s <= contact_time + 1e-9)]
    summary.update(stage1_keys(mpc, planner, max(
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

    from drake_handmpc.falls import FallStop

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
        from drake_handmpc.run_folder import sim_progress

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
    from drake_handmpc.hand_command import HandMode

    names = []
    for value in np.asarray(modes, dtype=float).reshape(-1):
        name = HandMode(int(round(value))).name
        if not names or names[-1] != name:
            names.append(name)
    return names


def _summary(log, plans, handles, root, wall, push, hand_enabled, fall_reason, fall_time_s,
             mpc_failures) -> dict:
    from drake_handmpc.hand_command import HandMode

    t = log["times_s"]
    names = [c.name for c in wall.contact_candidates()]
    state = handles.planner.planner_state(handles.planner.GetMyContextFromRoot(root))
    chosen = log["chosen_contact"][:, 0]
    chosen_indices = sorted({int(c) for c in chosen if c >= 0})
    in_contact = log["hand_contact"][:, 0] > 0.5
    modes = np.round(log["hand_mode"][:, 0]).astype(int)
    force_norm = np.linalg.norm(log["hand_force"], axis=1)
    # The applied force's component along the chosen candidate's normal, per sample, N.
    normals = np.array([c.normal for c in wall.contact_candidates()], dtype=float)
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
        "contact_duration_s": float(np.sum(in_contact) * LOG_PERIOD_S),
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
        # The y-plane wall's place (null for other surroundings).
        "wall_y_m": float(wall.wall_y_m) if isinstance(wall, WallSetup) else None,
    }
