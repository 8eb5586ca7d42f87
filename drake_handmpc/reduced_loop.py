"""The reduced closed loop: the Stage-1 MPC on the LIPM plant, with a wall, a push and
the hand planner, as package code a user can build on.

:func:`add_lipm_walk` adds ``WalkingMpcSystem`` + ``LipmPlant`` + the push (and N_D)
sources to a caller's ``DiagramBuilder``; :func:`build_lipm_push_diagram` adds the
``HandContactPlannerSystem`` and the ``ReducedHand`` (a kinematic hand on a
friction-limited wall) next to a :class:`WallSetup`; :func:`run_lipm_push` simulates
it and returns the log, the summary and every MPC plan. ``drake-handmpc lipm-walk``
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
from drake_handmpc.errors import ConfigError
from drake_handmpc.validation import require_finite_array, require_positive
from drake_handmpc.walking_mpc import Footholds, NoStepHalfPlane

LOG_PERIOD_S = 0.005
"""Sampling period of the logged signals, s."""

@dataclass
class LipmWalkHandles:
    """The systems :func:`add_lipm_walk` added (all inside one builder)."""

    walking_mpc: object
    plant: object
    reach_delay_source: object
    push_source: object
    loggers: dict = field(default_factory=dict)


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
    connect_reach_delay: bool = True,
    body_half_planes: tuple[NoStepHalfPlane, ...] | list[NoStepHalfPlane] = (),
) -> LipmWalkHandles:
    """Adds ``WalkingMpcSystem`` + ``LipmPlant`` + push (and N_D) sources to ``builder``.

    Connections: plant ``com_state`` -> MPC ``com_state``; MPC ``com_desired``
    and ``footstep_plan`` -> plant; push trajectory -> plant ``push_force``;
    a constant N_D -> MPC ``reach_delay_steps`` (unless ``connect_reach_delay``
    is False, for a planner that drives it). The plant's ``hand_force`` and
    ``hand_point`` stay free (zero hand force) for the caller.

    Args:
        builder: a pydrake DiagramBuilder.
        robot, gait, mpc, push: configuration (validated).
        velocity_xy: (2,) commanded CoM velocity, m/s.
        no_step_half_planes: footstep centres p satisfy ``n . p >= d``.
        reach_delay_steps: N_D (steps), constant.
        duration_s: planned simulated time, s (sizes the push trajectory).
        connect_reach_delay: False leaves the MPC's ``reach_delay_steps`` free.
        body_half_planes: the plant's CoM keep-out half-planes (a wall the
            trunk must not touch; see :class:`LipmPlant`).
    """
    from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource

    from drake_handmpc.systems.lipm_plant import LipmPlant
    from drake_handmpc.systems.walking_mpc_system import WalkingMpcSystem

    robot = robot or RobotConfig()
    gait = gait or GaitConfig()
    mpc = mpc or MpcConfig()
    push = push or PushConfig()
    push.validate("push")
    require_positive("duration_s", duration_s)
    velocity = require_finite_array("velocity_xy", velocity_xy, (2,))
    mpc_system = builder.AddNamedSystem("walking_mpc", WalkingMpcSystem.from_config(
        robot=robot, gait=gait, mpc=mpc, no_step_half_planes=no_step_half_planes,
        reference_velocity_xy=velocity,
    ))
    delay = int(reach_delay_steps)
    if delay != reach_delay_steps or not 0 <= delay < mpc.horizon_steps:
        raise ConfigError(
            f"reach_delay_steps={reach_delay_steps!r} must be an integer in "
            f"[0, mpc.horizon_steps={mpc.horizon_steps})"
        )
    footholds: Footholds = mpc_system.mpc.initial_footholds()
    plant = builder.AddNamedSystem("lipm_plant", LipmPlant(
        robot=robot,
        initial_footholds=np.vstack([footholds.left_xy, footholds.right_xy]),
        initial_com_xy=0.5 * (footholds.left_xy + footholds.right_xy),
        update_period_s=mpc.period_s / 10.0,
        body_half_planes=body_half_planes,
    ))
    builder.Connect(plant.get_com_state_output_port(), mpc_system.get_com_state_input_port())
    builder.Connect(mpc_system.get_com_desired_output_port(),
                    plant.get_com_desired_input_port())
    builder.Connect(mpc_system.get_footstep_plan_output_port(),
                    plant.get_footstep_plan_input_port())
    push_source = builder.AddNamedSystem(
        "push_force", TrajectorySource(push_force_trajectory(push, duration_s))
    )
    builder.Connect(push_source.get_output_port(), plant.get_push_force_input_port())
    delay_source = None
    if connect_reach_delay:
        delay_source = builder.AddNamedSystem(
            "reach_delay_steps", ConstantVectorSource([float(delay)])
        )
        builder.Connect(delay_source.get_output_port(),
                        mpc_system.get_reach_delay_steps_input_port())
    return LipmWalkHandles(walking_mpc=mpc_system, plant=plant,
                           reach_delay_source=delay_source, push_source=push_source)


def logged_signals(loggers: dict, root_context) -> dict:
    """``{"times_s": (T,), name: (T, n)}`` from named VectorLogSinks sampled at one period."""
    log = {}
    for name, logger in loggers.items():
        data = logger.FindLog(root_context)
        log["times_s"] = data.sample_times().copy()
        log[name] = data.data().T.copy()
    return log



SHOULDER_OFFSET_W = (0.0, 0.18, 0.45)
"""Left shoulder relative to the CoM, world frame, m (the humanoid's nominal stance)."""


@dataclass
class WallSetup:
    """A wall parallel to the x axis on the robot's left.

    Attributes:
        wall_y_m: the wall face is the plane y = wall_y_m (m).
        foot_clearance_m: footstep centres keep y <= wall_y - clearance (m; paper 0.35).
        body_clearance_m: the trunk touches the wall when the CoM is closer than
            this to the face (m): the shoulder sits 0.18 m beside the CoM
            (``SHOULDER_OFFSET_W``) and the upper arm adds ~0.07 m. The reduced
            model counts that as a fall (``LipmPlant.body_half_planes``).
        candidates: contact candidates on the face (normal -y, toward the robot).
    """

    wall_y_m: float = 0.75
    foot_clearance_m: float = 0.35
    body_clearance_m: float = 0.25
    candidates: list = field(default_factory=list)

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


@dataclass
class LipmPushHandles:
    walk: object
    planner: object
    hand: object
    loggers: dict = field(default_factory=dict)


def build_lipm_push_diagram(wall: WallSetup, push: PushConfig, *, hand_enabled: bool = True,
                            robot: RobotConfig | None = None, gait: GaitConfig | None = None,
                            mpc: MpcConfig | None = None,
                            planner: ContactPlannerConfig | None = None,
                            duration_s: float = 6.0, force_time_constant: float = 0.02):
    """The reduced closed loop with the hand planner; returns (diagram, handles)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput, MatrixGain

    from drake_handmpc.systems.hand_contact_planner_system import (
        HandCommandVectors,
        HandContactPlannerSystem,
    )
    from drake_handmpc.systems.reduced_hand import ReducedHand

    robot = robot or RobotConfig()
    mpc = mpc or MpcConfig()
    planner_config = (planner or default_planner_config()).validate()
    builder = DiagramBuilder()
    walk = add_lipm_walk(builder, robot=robot, gait=gait, mpc=mpc, push=push,
                         no_step_half_planes=[wall.half_plane()], duration_s=duration_s,
                         connect_reach_delay=False, body_half_planes=[wall.body_half_plane()])
    planner_system = builder.AddNamedSystem("hand_contact_planner", HandContactPlannerSystem(
        wall.candidates, planner_config, robot, mpc_period_s=mpc.period_s,
        horizon_steps=mpc.horizon_steps, period_s=0.01, enabled=hand_enabled))
    # Shoulder = CoM position + a constant offset.
    select = np.hstack([np.eye(3), np.zeros((3, 3))])
    com_position = builder.AddSystem(MatrixGain(select))
    offset = builder.AddSystem(ConstantVectorSource(np.asarray(SHOULDER_OFFSET_W)))
    shoulder = builder.AddNamedSystem("shoulder", Adder(2, 3))
    builder.Connect(walk.plant.get_com_state_output_port(), com_position.get_input_port())
    builder.Connect(com_position.get_output_port(), shoulder.get_input_port(0))
    builder.Connect(offset.get_output_port(), shoulder.get_input_port(1))
    initial_hand = (np.array([0.0, 0.0, robot.com_height_m]) + np.asarray(SHOULDER_OFFSET_W)
                    + np.array([0.0, 0.0, -0.55]))
    hand = builder.AddNamedSystem("hand", ReducedHand(
        initial_hand, hand_speed=planner_config.hand_speed,
        arm_length=planner_config.arm_length, force_time_constant=force_time_constant))
    mpc_system = walk.walking_mpc
    builder.Connect(mpc_system.get_walking_plan_output_port(),
                    planner_system.get_walking_plan_input_port())
    builder.Connect(walk.plant.get_com_state_output_port(),
                    planner_system.get_com_state_input_port())
    builder.Connect(shoulder.get_output_port(), planner_system.get_shoulder_position_input_port())
    builder.Connect(shoulder.get_output_port(), hand.get_shoulder_position_input_port())
    builder.Connect(hand.get_hand_position_output_port(),
                    planner_system.get_hand_position_input_port())
    builder.Connect(hand.get_hand_contact_output_port(),
                    planner_system.get_hand_contact_input_port())
    builder.Connect(planner_system.get_reach_delay_steps_output_port(),
                    mpc_system.get_reach_delay_steps_input_port())
    builder.Connect(planner_system.get_hand_command_output_port(),
                    hand.get_hand_command_input_port())
    # The logged hand signals, unpacked from the command.
    command_vectors = builder.AddNamedSystem("hand_command_vectors", HandCommandVectors())
    builder.Connect(planner_system.get_hand_command_output_port(),
                    command_vectors.get_hand_command_input_port())
    builder.Connect(hand.get_hand_force_output_port(), walk.plant.get_hand_force_input_port())
    builder.Connect(hand.get_hand_position_output_port(),
                    walk.plant.get_hand_point_input_port())
    ports = {
        "com_state": walk.plant.get_com_state_output_port(),
        "zmp": walk.plant.get_zmp_output_port(),
        "foot_state": walk.plant.get_foot_state_output_port(),
        "fallen": walk.plant.get_fallen_output_port(),
        "com_desired": mpc_system.get_com_desired_output_port(),
        "push_force": walk.push_source.get_output_port(),
        "hand_mode": command_vectors.GetOutputPort("hand_mode"),
        "chosen_contact": command_vectors.GetOutputPort("chosen_contact"),
        "reach_delay_steps": planner_system.get_reach_delay_steps_output_port(),
        "hand_force_desired": command_vectors.GetOutputPort("hand_force_desired"),
        "hand_force": hand.get_hand_force_output_port(),
        "hand_position": hand.get_hand_position_output_port(),
        "hand_contact": hand.get_hand_contact_output_port(),
        "slip_count": hand.get_slip_count_output_port(),
    }
    handles = LipmPushHandles(walk=walk, planner=planner_system, hand=hand)
    for name, port in ports.items():
        handles.loggers[name] = LogVectorOutput(port, builder, LOG_PERIOD_S)
    return builder.Build(), handles


def run_lipm_push(wall: WallSetup | None = None, push: PushConfig | None = None, *,
                  hand_enabled: bool = True, duration_s: float = 6.0,
                  robot: RobotConfig | None = None, mpc: MpcConfig | None = None,
                  planner: ContactPlannerConfig | None = None, progress: bool = False) -> dict:
    """Simulates the reduced closed loop; returns ``{"summary", "log", "plans"}``.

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

    Sets the integrator (RK3 with error control: the dynamics are Lipschitz, the ZMP being
    a projection, and only inputs jump, at the MPC ticks and the push edges) and the fall
    monitor, then advances tick by tick: the MPC update at k T runs at the start of the
    step after AdvanceTo(k T), so half a period later the plan of k T is stored. ``plans``
    holds the walking plan of every MPC tick, in time order. ``finish`` advances to
    ``duration_s`` once more after the last tick when no fall stopped the run.
    """
    import time

    from drake_handmpc.falls import FallStop

    integrator = simulator.get_mutable_integrator()
    integrator.set_maximum_step_size(0.01)
    integrator.set_target_accuracy(1e-5)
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
    state = handles.planner.planner_state(handles.planner.GetMyContextFromRoot(root))
    chosen = log["chosen_contact"][:, 0]
    chosen_indices = sorted({int(c) for c in chosen if c >= 0})
    in_contact = log["hand_contact"][:, 0] > 0.5
    modes = np.round(log["hand_mode"][:, 0]).astype(int)
    force_norm = np.linalg.norm(log["hand_force"], axis=1)
    fell = bool(fall_reason)
    released = np.flatnonzero((modes[1:] == HandMode.RELEASING) & (modes[:-1] != modes[1:]))
    relaxed = sum(1 for p in plans if "constraint softened" in p.status)
    return {
        "command": "lipm-push",
        "fell": fell,
        "fall_reason": fall_reason,
        "fall_time_s": float(fall_time_s) if fell else None,
        "hand_enabled": bool(hand_enabled),
        "chosen_contact": (wall.candidates[chosen_indices[0]].name if chosen_indices else None),
        "chosen_contacts": [wall.candidates[i].name for i in chosen_indices],
        "mode_sequence": mode_sequence(log["hand_mode"][:, 0]),
        "contact_time_s": float(t[np.argmax(in_contact)]) if in_contact.any() else None,
        "contact_duration_s": float(np.sum(in_contact) * LOG_PERIOD_S),
        "release_time_s": float(t[released[0] + 1]) if released.size else None,
        "max_hand_force_n": float(np.max(force_norm)) if force_norm.size else None,
        "slip_ticks": int(log["slip_count"][-1, 0]),
        "max_slack_m": float(np.max(np.abs(log["plan_slack"]))) if plans else None,
        "final_slack_m": float(np.max(np.abs(log["plan_slack"][-1]))) if plans else None,
        "max_com_y_m": float(np.max(log["com_state"][:, 1])),
        "miqp_solves": int(state.miqp_solves),
        "force_qp_solves": int(state.force_solves),
        "force_qp_infeasible": int(state.force_infeasible),
        "mpc_failures": int(mpc_failures),
        "mpc_solves_terminal_softened": int(relaxed),
        "push_force_n": float(push.force_n),
        "push_start_s": float(push.start_s),
        "push_duration_s": float(push.duration_s),
        "push_impulse_ns": float(push.force_n * push.duration_s),
        "wall_y_m": float(wall.wall_y_m),
    }
