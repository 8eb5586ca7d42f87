"""Push toward a wall on the reduced model, with and without the hand (Algorithm 1).

``drake-handmpc lipm-push`` runs the Stage-1 MPC on the LIPM plant next to a
wall on the robot's left (+y), with footsteps kept ``--foot-clearance`` from the
wall face (a no-step half-plane), contact candidates on the wall, the
``HandContactPlannerSystem`` choosing one by the MIQP when the slack turns
non-zero, and the ``ReducedHand`` (kinematic hand + friction-limited wall)
applying the planned force. The push acts toward the wall. ``--no-hand`` runs
the same push with the planner disabled.

Writes into ``--out DIR``: ``log.npz``, ``lipm_push.png`` (the paper's Fig. 2:
ZMP with the shifted support polygon; hand force; mode over time) and
``summary.json`` (``fell``, ``fall_reason``, ``chosen_contact``,
``mode_sequence``, ``max_hand_force_n``, ``slip_ticks``, ...).

A fall is the :class:`~drake_handmpc.systems.lipm_plant.LipmPlant` criterion:
the capture point more than 0.5 m outside the region of LIPM ZMPs the feet
and the applied hand force can give (so leaning on the wall through the hand
is not a fall), or the CoM closer than ``WallSetup.body_clearance_m`` (0.25 m)
to the wall face (the trunk touches it). The run stops at the fall.

Measured (push at 1.7 s, 0.1 s long, toward the wall, default wall, hand
speed 1 m/s, 6 s runs, 10 N steps): stepping alone recovers up to 80 N and
falls from 85 N; with the hand the robot recovers up to 180 N and falls from
190 N; so "falls without, recovers with" holds for 85-180 N and the default
push is 135 N, the middle. After the recovery the robot walks on with its
wall-side foot at the no-step limit, which the 0.1-scaled conservative
polygon calls marginal: once the hand has let go, the plan asks for slack
again and the hand comes back for a second, light contact (about 10 N).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_handmpc.config import GaitConfig, MpcConfig, PushConfig, RobotConfig
from drake_handmpc.contact_planner import ContactPlannerConfig
from drake_handmpc.contacts import ContactCandidate, rotation_from_normal
from drake_handmpc.validation import require_finite_scalar, require_positive
from drake_handmpc.walking_mpc import NoStepHalfPlane

LOG_PERIOD_S = 0.005
"""Sampling period of the logged signals, s."""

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


SLACK_TRIGGER_THRESHOLD_M = 0.05
"""The hand is called when the Stage-1 slack exceeds 5 cm (~28 N of hand force at 1.1 m).

Smaller slack is left to the feet: the real foot reaches 5.4 cm beyond the
paper's 0.1-scaled conservative box laterally. With the terminal capture
constraint a push the stepping cannot absorb asks for slack at the bound
(0.5 m) on the next MPC tick, so the threshold does not delay the reach. After
a recovery the robot walks with its wall-side foot at the no-step limit, a
stance the 0.1-scaled polygon calls marginal: the plan then asks for 1-10 cm
of slack once the hand is gone (N_D back to the reach time); at a 1 cm
trigger the hand went from RELEASING straight back to REACHING."""
RELEASE_THRESHOLD_M = 0.003
"""The hand lets go once the whole planned slack is below 3 mm (~1.7 N of force).

ContactPlannerConfig's 1e-4 m is within reach of the penalty residue of a
plan whose N_D is 0 (the hand in contact makes slack available from the first
sample): the hand then stayed on the wall for seconds holding ~1 N."""


def default_planner_config(**overrides) -> ContactPlannerConfig:
    """The hand planner settings ``lipm-push`` uses (ContactPlannerConfig with overrides).

    Differs from ContactPlannerConfig's defaults in the trigger and release
    thresholds (``SLACK_TRIGGER_THRESHOLD_M``, ``RELEASE_THRESHOLD_M``).
    """
    settings = {"slack_trigger_threshold": SLACK_TRIGGER_THRESHOLD_M,
                "release_threshold": RELEASE_THRESHOLD_M, **overrides}
    return ContactPlannerConfig(**settings).validate()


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

    from drake_handmpc.experiments.lipm_walk import add_lipm_walk
    from drake_handmpc.systems.hand_contact_planner_system import HandContactPlannerSystem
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
        wall.candidates, initial_hand, hand_speed=planner_config.hand_speed,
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
    for name in ("hand_mode", "chosen_contact", "hand_target", "hand_force_desired"):
        builder.Connect(getattr(planner_system, f"get_{name}_output_port")(),
                        getattr(hand, f"get_{name}_input_port")())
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
        "hand_mode": planner_system.get_hand_mode_output_port(),
        "chosen_contact": planner_system.get_chosen_contact_output_port(),
        "reach_delay_steps": planner_system.get_reach_delay_steps_output_port(),
        "hand_force_desired": planner_system.get_hand_force_desired_output_port(),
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

    The run ends at ``duration_s`` or when the plant's fall flag rises (past a
    fall the reduced model has no meaning: it would lean through the wall).
    ``plans`` holds the walking plan of every MPC tick; ``log`` the signals
    sampled every ``LOG_PERIOD_S`` plus ``hand_zmp_shift`` (the Delta Z the
    applied hand force gives through eq. 7), ``plan_times_s`` and ``plan_slack``.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus

    from drake_handmpc.experiments.lipm_walk import logged_signals
    from drake_handmpc.lipm import delta_zmp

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
    integrator = simulator.get_mutable_integrator()
    integrator.set_maximum_step_size(0.01)
    integrator.set_target_accuracy(1e-5)
    root = simulator.get_mutable_context()
    plant = handles.walk.plant
    plant_context = plant.GetMyContextFromRoot(root)
    mpc_system = handles.walk.walking_mpc
    mpc_context = mpc_system.GetMyContextFromRoot(root)

    def stop_at_fall(context):
        if plant.get_fallen_output_port().Eval(plant_context)[0] > 0.5:
            return EventStatus.ReachedTermination(plant, "fallen")
        return EventStatus.Succeeded()

    simulator.set_monitor(stop_at_fall)
    simulator.Initialize()
    period = mpc.period_s
    ticks = int(math.floor(duration_s / period + 1e-9))
    iterator = range(ticks + 1)
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc="lipm-push", unit="tick", leave=False)
    plans = {}
    for k in iterator:
        # The MPC update at k T runs at the start of the step after AdvanceTo(k T);
        # half a period later the plan of k T is stored.
        status = simulator.AdvanceTo(min((k + 0.5) * period, duration_s))
        plan = mpc_system.current_plan(mpc_context)
        plans[round(plan.start_time_s / period)] = plan
        if status.reason() == status.ReturnReason.kReachedTerminationCondition:
            break
    plan_list = [plans[key] for key in sorted(plans)]
    log = logged_signals(handles.loggers, root)
    com = log["com_state"]
    com_xyz = np.column_stack([com[:, :2], np.full(len(com), robot.com_height_m)])
    log["hand_zmp_shift"] = delta_zmp(robot.mass_kg, com_xyz, log["com_desired"][:, 6:8],
                                      log["hand_position"], log["hand_force"])
    log["plan_times_s"] = np.array([p.start_time_s for p in plan_list])
    log["plan_slack"] = np.array([p.slack for p in plan_list])
    log["plan_failed"] = np.array([p.failed for p in plan_list])
    # The run stops on the update that latched the fall, possibly before the
    # logger's next sample: the plant's own state says whether and why.
    fall_reason = plant.fall_reason(plant_context)
    summary = _summary(log, plan_list, handles, root, wall, push, hand_enabled, fall_reason,
                       root.get_time(), mpc_system.failure_count(mpc_context))
    return {"summary": summary, "log": log, "plans": plan_list}


def mode_sequence(modes) -> list[str]:
    """The logged ``hand_mode`` samples as the list of modes visited, repeats merged."""
    from drake_handmpc.systems.hand_contact_planner_system import HandMode

    names = []
    for value in np.asarray(modes, dtype=float).reshape(-1):
        name = HandMode(int(round(value))).name
        if not names or names[-1] != name:
            names.append(name)
    return names


def _summary(log, plans, handles, root, wall, push, hand_enabled, fall_reason, end_time_s,
             mpc_failures) -> dict:
    from drake_handmpc.systems.hand_contact_planner_system import HandMode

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
        "fell": fell,
        "fall_reason": fall_reason,
        "fall_time_s": float(end_time_s) if fell else None,
        "end_time_s": float(end_time_s),
        "hand_enabled": bool(hand_enabled),
        "chosen_contact": (wall.candidates[chosen_indices[0]].name if chosen_indices else None),
        "chosen_contacts": [wall.candidates[i].name for i in chosen_indices],
        "mode_sequence": mode_sequence(log["hand_mode"][:, 0]),
        "contact_time_s": float(t[np.argmax(in_contact)]) if in_contact.any() else None,
        "contact_duration_s": float(np.sum(in_contact) * LOG_PERIOD_S),
        "release_time_s": float(t[released[0] + 1]) if released.size else None,
        "max_hand_force_n": float(np.max(force_norm)),
        "slip_ticks": int(log["slip_count"][-1, 0]),
        "max_slack_m": float(np.max(np.abs(log["plan_slack"]))) if plans else 0.0,
        "final_slack_m": float(np.max(np.abs(log["plan_slack"][-1]))) if plans else 0.0,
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


def plot_lipm_push(log: dict, robot: RobotConfig, scale: float, path: Path, title: str) -> None:
    """The paper's Fig. 2 on the y axis: ZMP with the shifted support polygon; force; mode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["times_s"]
    feet = log["foot_state"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=True)
    ax = axes[0]
    half = 0.5 * robot.foot_width_m
    lo = np.full(len(t), np.inf)
    hi = np.full(len(t), -np.inf)
    lo_c = np.full(len(t), np.inf)
    hi_c = np.full(len(t), -np.inf)
    for foot in range(2):
        down = feet[:, 4 + foot] > 0.5
        center = feet[:, 2 * foot + 1]
        lo = np.where(down, np.minimum(lo, center - half), lo)
        hi = np.where(down, np.maximum(hi, center + half), hi)
        lo_c = np.where(down, np.minimum(lo_c, center - scale * half), lo_c)
        hi_c = np.where(down, np.maximum(hi_c, center + scale * half), hi_c)
    shift = log["hand_zmp_shift"][:, 1]
    ax.fill_between(t, lo, hi, color="0.85", label="support polygon (real)")
    ax.fill_between(t, lo_c, hi_c, color="tab:green", alpha=0.35, label="conservative polygon")
    ax.fill_between(t, lo_c - shift, hi_c - shift, color="tab:orange", alpha=0.35,
                    label="shifted by the hand (eq. 6)")
    ax.plot(t, log["com_state"][:, 1], "tab:blue", label="CoM y")
    ax.plot(t, log["zmp"][:, 1], "tab:red", lw=0.8, label="ZMP of the feet")
    ax.plot(t, log["zmp"][:, 1] - shift, "k--", lw=0.8, label="Z_lipm = ZMP - Delta Z")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    ax = axes[1]
    for i, name in enumerate("xyz"):
        ax.plot(t, log["hand_force_desired"][:, i], lw=0.8, ls="--", label=f"desired f_{name}")
        ax.plot(t, log["hand_force"][:, i], lw=1.2, label=f"applied f_{name}")
    ax2 = ax.twinx()
    ax2.plot(t, log["push_force"][:, 1], "k:", lw=0.8)
    ax2.set_ylabel("push y (N)")
    ax.set_ylabel("hand force on robot (N)")
    ax.legend(loc="upper left", fontsize=8, ncol=3)
    ax = axes[2]
    ax.step(t, log["hand_mode"][:, 0], where="post", label="mode")
    ax.step(t, log["reach_delay_steps"][:, 0] / 10.0, where="post", label="N_D / 10")
    ax.set_yticks([0, 1, 2, 3], ["IDLE", "REACHING", "IN_CONTACT", "RELEASING"])
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.validation import finite_float_arg, nonnegative_float_arg, positive_float_arg

    parser.add_argument("--duration", type=positive_float_arg, default=6.0,
                        help="simulated time, s")
    parser.add_argument("--push-force", type=nonnegative_float_arg, default=DEFAULT_PUSH_FORCE_N,
                        help="push toward the wall, N")
    parser.add_argument("--push-start", type=nonnegative_float_arg, default=DEFAULT_PUSH_START_S,
                        help="push onset, s (the push must end within --duration)")
    parser.add_argument("--push-duration", type=nonnegative_float_arg,
                        default=DEFAULT_PUSH_DURATION_S, help="push length, s")
    parser.add_argument("--wall-y", type=finite_float_arg, default=0.75,
                        help="wall face at y = WALL_Y, m")
    parser.add_argument("--mu", type=positive_float_arg, default=1.0,
                        help="friction of every candidate")
    parser.add_argument("--formulation", choices=("qp1", "qp2"), default="qp1")
    parser.add_argument("--method", choices=("enumerate", "branch_and_bound", "gurobi"),
                        default="enumerate", help="MIQP back end")
    parser.add_argument("--hand-speed", type=positive_float_arg, default=None,
                        help="hand speed of the reach model, m/s (default: ContactPlannerConfig's)")
    parser.add_argument("--no-terminal-constraint", action="store_true",
                        help="Stage-1 MPC without the terminal capture constraint")
    parser.add_argument("--no-hand", action="store_true", help="disable the hand planner")
    parser.add_argument("--out", type=Path, default=Path("out/lipm_push"))


def check_arguments(args) -> None:
    """Refuses flag values no run could honour, naming the flag."""
    from drake_handmpc.errors import ConfigError
    from drake_handmpc.validation import check_push_window

    check_push_window(args.push_force, args.push_start, args.push_duration, args.duration)
    if args.no_hand and args.hand_speed is not None:
        raise ConfigError(f"--hand-speed {args.hand_speed!r} has no effect with --no-hand")
    clearance = WallSetup().foot_clearance_m
    if args.wall_y <= clearance:
        raise ConfigError(f"--wall-y {args.wall_y!r} m must be > the foot clearance "
                          f"{clearance} m: the robot starts at y = 0, facing the wall at +y")


def run(args) -> int:
    check_arguments(args)
    robot = RobotConfig()
    mpc = MpcConfig(terminal_capture_constraint=not args.no_terminal_constraint).validate()
    wall = default_wall(require_finite_scalar("wall_y", args.wall_y), mu=args.mu)
    push = PushConfig(force_n=args.push_force, start_s=args.push_start,
                      duration_s=args.push_duration, direction=[0.0, 1.0]).validate("push")
    speed = {} if args.hand_speed is None else {"hand_speed": args.hand_speed}
    planner = default_planner_config(formulation=args.formulation, method=args.method, **speed)
    result = run_lipm_push(wall, push, hand_enabled=not args.no_hand, duration_s=args.duration,
                           robot=robot, mpc=mpc, planner=planner, progress=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out / "log.npz", **result["log"])
    title = f"push {push.force_n:g} N x {push.duration_s:g} s toward the wall, " + (
        "hand disabled" if args.no_hand else "hand enabled")
    plot_lipm_push(result["log"], robot, mpc.support_polygon_scale, out / "lipm_push.png", title)
    with open(out / "summary.json", "w") as stream:
        json.dump(result["summary"], stream, indent=2)
    print(json.dumps(result["summary"], indent=2))
    print(f"wrote {out}/log.npz, lipm_push.png, summary.json")
    return 0
