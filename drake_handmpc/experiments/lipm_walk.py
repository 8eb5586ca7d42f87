"""Stage-1 MPC walking the reduced LIPM plant, with an optional push and no-step wall.

``drake-handmpc lipm-walk`` writes into ``--out DIR``: ``log.npz`` (CoM, ZMP,
feet, push over time; every MPC plan's slack and solve time), ``lipm_walk.png``
(CoM, ZMP, footholds and support polygons over time, and a top view) and
``summary.json`` (``fell``, ``max_zmp_violation_m``, ``max_slack_m``,
``mpc_failures``, ``mpc_solve_ms_median``, ...).

Library use: :func:`add_lipm_walk` adds the MPC, the plant and the sources to a
``DiagramBuilder`` (so ``lipm-push`` can add the hand planner before building);
:func:`build_lipm_walk_diagram` builds it with loggers; :func:`run_lipm_walk`
simulates and returns the log and the summary.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_handmpc.config import GaitConfig, MpcConfig, PushConfig, RobotConfig
from drake_handmpc.errors import ConfigError
from drake_handmpc.validation import check_push_window, require_finite_array, require_positive
from drake_handmpc.walking_mpc import Footholds, NoStepHalfPlane

LOG_PERIOD_S = 0.005
"""Sampling period of the logged signals, seconds."""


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
    mpc_system = builder.AddNamedSystem("walking_mpc", WalkingMpcSystem(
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


def build_lipm_walk_diagram(**kwargs):
    """Builds the closed loop of :func:`add_lipm_walk` with loggers; returns (diagram, handles).

    Loggers (``handles.loggers``, sampled every ``LOG_PERIOD_S``): ``com_state``
    (6), ``zmp`` (2), ``com_desired`` (9), ``foot_state`` (6), ``fallen`` (1),
    ``push_force`` (3).
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    builder = DiagramBuilder()
    handles = add_lipm_walk(builder, **kwargs)
    plant, mpc_system = handles.plant, handles.walking_mpc
    ports = {
        "com_state": plant.get_com_state_output_port(),
        "zmp": plant.get_zmp_output_port(),
        "foot_state": plant.get_foot_state_output_port(),
        "fallen": plant.get_fallen_output_port(),
        "com_desired": mpc_system.get_com_desired_output_port(),
        "push_force": handles.push_source.get_output_port(),
    }
    for name, port in ports.items():
        handles.loggers[name] = LogVectorOutput(port, builder, LOG_PERIOD_S)
    diagram = builder.Build()
    return diagram, handles


def logged_signals(loggers: dict, root_context) -> dict:
    """``{"times_s": (T,), name: (T, n)}`` from named VectorLogSinks sampled at one period."""
    log = {}
    for name, logger in loggers.items():
        data = logger.FindLog(root_context)
        log["times_s"] = data.sample_times().copy()
        log[name] = data.data().T.copy()
    return log


def conservative_violation(zmp_xy, foot_state, robot: RobotConfig, scale: float) -> np.ndarray:
    """(T,) distance (m) of each logged ZMP from the conservative support region.

    The region is the convex hull of the foot boxes of the feet on the ground,
    each scaled by ``scale`` about its centre (in single support: the stance
    foot's conservative box).
    """
    from drake_handmpc.systems.lipm_plant import distance_to_polygon, support_polygon

    length, width = scale * robot.foot_length_m, scale * robot.foot_width_m
    out = np.zeros(len(zmp_xy))
    for k, (zmp, feet) in enumerate(zip(zmp_xy, foot_state, strict=True)):
        centers = [feet[0:2]] * int(feet[4] > 0.5) + [feet[2:4]] * int(feet[5] > 0.5)
        if not centers:
            centers = [feet[0:2], feet[2:4]]
        out[k] = distance_to_polygon(zmp, support_polygon(centers, length, width))
    return out


def run_lipm_walk(
    duration_s: float = 10.0,
    robot: RobotConfig | None = None,
    gait: GaitConfig | None = None,
    mpc: MpcConfig | None = None,
    push: PushConfig | None = None,
    velocity_xy=(0.0, 0.0),
    no_step_half_planes=(),
    reach_delay_steps: int = 4,
    progress: bool = False,
) -> dict:
    """Simulates the closed loop for ``duration_s`` seconds; returns log and summary.

    Returns:
        dict with ``summary`` (the summary.json content) and ``log`` (arrays:
        ``times_s``, ``com_state``, ``zmp``, ``com_desired``, ``foot_state``,
        ``fallen``, ``push_force``, ``zmp_violation_m``; per MPC tick
        ``plan_times_s``, ``plan_slack`` (K, N, 2), ``plan_solve_ms``,
        ``plan_failed``, ``footsteps`` (landed, (M, 3): touchdown time, x, y)),
        and ``plans`` (the list of WalkingPlan).
    """
    from pydrake.systems.analysis import Simulator

    robot = robot or RobotConfig()
    mpc = mpc or MpcConfig()
    gait = gait or GaitConfig()
    require_positive("duration_s", duration_s)
    diagram, handles = build_lipm_walk_diagram(
        robot=robot, gait=gait, mpc=mpc, push=push, velocity_xy=velocity_xy,
        no_step_half_planes=no_step_half_planes, reach_delay_steps=reach_delay_steps,
        duration_s=duration_s,
    )
    simulator = Simulator(diagram)
    # RK3 with error control; the dynamics are Lipschitz (the ZMP is a
    # projection) and only inputs jump, at the MPC ticks and the push edges.
    integrator = simulator.get_mutable_integrator()
    integrator.set_maximum_step_size(0.01)
    integrator.set_target_accuracy(1e-5)
    root = simulator.get_mutable_context()
    mpc_system = handles.walking_mpc
    mpc_context = mpc_system.GetMyContextFromRoot(root)
    simulator.Initialize()
    period = mpc.period_s
    ticks = int(math.floor(duration_s / period + 1e-9))
    plans = {}
    iterator = range(ticks + 1)
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc="lipm-walk", unit="tick", leave=False)
    for k in iterator:
        # The update at k T is processed at the start of the step after
        # AdvanceTo(k T); half a period later the plan of k T is stored.
        simulator.AdvanceTo(min((k + 0.5) * period, duration_s))
        plan = mpc_system.current_plan(mpc_context)
        plans[round(plan.start_time_s / period)] = plan
    simulator.AdvanceTo(duration_s)
    plan_list = [plans[key] for key in sorted(plans)]
    log = logged_signals(handles.loggers, root)
    log["zmp_violation_m"] = conservative_violation(
        log["zmp"], log["foot_state"], robot, mpc.support_polygon_scale
    )
    log["plan_times_s"] = np.array([p.start_time_s for p in plan_list])
    log["plan_slack"] = np.array([p.slack for p in plan_list])
    log["plan_solve_ms"] = np.array([p.solve_time_s * 1e3 for p in plan_list])
    log["plan_failed"] = np.array([p.failed for p in plan_list])
    landed = {}
    for p in plan_list:
        for step in p.footsteps:
            if step.touchdown_time_s <= duration_s + 1e-9:
                landed[round(step.touchdown_time_s / period)] = step
    log["footsteps"] = np.array(
        [[s.touchdown_time_s, *s.position_xy] for _, s in sorted(landed.items())]
    ).reshape(-1, 3)
    solved = log["plan_solve_ms"][~log["plan_failed"]]
    summary = {
        "duration_s": float(duration_s),
        "fell": bool(log["fallen"][-1, 0] > 0.5),
        "max_zmp_violation_m": float(np.max(log["zmp_violation_m"])),
        "max_slack_m": float(np.max(np.abs(log["plan_slack"]))) if plan_list else 0.0,
        "mpc_failures": int(mpc_system.failure_count(mpc_context)),
        "mpc_solves": int(mpc_system.solve_count(mpc_context)),
        "mpc_solve_ms_median": float(np.median(solved)) if solved.size else float("nan"),
        "mpc_solve_ms_p90": float(np.percentile(solved, 90)) if solved.size else float("nan"),
        "solver": mpc.solver,
        "reach_delay_steps": int(reach_delay_steps),
        "velocity_command_mps": [float(v) for v in velocity_xy],
        "final_com_xy": [float(v) for v in log["com_state"][-1, :2]],
        "footsteps_landed": int(log["footsteps"].shape[0]),
    }
    return {"summary": summary, "log": log, "plans": plan_list}


def plot_lipm_walk(log: dict, robot: RobotConfig, scale: float, path: Path) -> None:
    """Writes the figure: x and y over time with support polygons, and a top view."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    t = log["times_s"]
    com, zmp, feet = log["com_state"], log["zmp"], log["foot_state"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 11))
    half = 0.5 * np.array([robot.foot_length_m, robot.foot_width_m])
    for axis, ax in enumerate(axes[:2]):
        name = "xy"[axis]
        lo = np.full(len(t), np.inf)
        hi = np.full(len(t), -np.inf)
        lo_c = np.full(len(t), np.inf)
        hi_c = np.full(len(t), -np.inf)
        for foot in range(2):
            down = feet[:, 4 + foot] > 0.5
            center = feet[:, 2 * foot + axis]
            lo = np.where(down, np.minimum(lo, center - half[axis]), lo)
            hi = np.where(down, np.maximum(hi, center + half[axis]), hi)
            lo_c = np.where(down, np.minimum(lo_c, center - scale * half[axis]), lo_c)
            hi_c = np.where(down, np.maximum(hi_c, center + scale * half[axis]), hi_c)
        ax.fill_between(t, lo, hi, color="0.85", label="support polygon (real)")
        ax.fill_between(t, lo_c, hi_c, color="tab:green", alpha=0.4,
                        label=f"conservative (x{scale:g})")
        ax.plot(t, com[:, axis], "tab:blue", label="CoM")
        ax.plot(t, zmp[:, axis], "tab:red", lw=0.8, label="ZMP")
        push = log["push_force"][:, axis]
        if np.any(push != 0.0):
            ax2 = ax.twinx()
            ax2.plot(t, push, "k:", lw=0.8)
            ax2.set_ylabel("push (N)")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{name} (m)")
        ax.legend(loc="upper left", fontsize=8)
    ax = axes[2]
    for x, y in log["footsteps"][:, 1:]:
        ax.add_patch(Rectangle((x - half[0], y - half[1]), 2 * half[0], 2 * half[1],
                               fill=False, color="0.4"))
    for x, y in (feet[0, 0:2], feet[0, 2:4]):
        ax.add_patch(Rectangle((x - half[0], y - half[1]), 2 * half[0], 2 * half[1],
                               fill=False, color="0.4", ls="--"))
    ax.plot(com[:, 0], com[:, 1], "tab:blue", label="CoM")
    ax.plot(zmp[:, 0], zmp[:, 1], "tab:red", lw=0.8, label="ZMP")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("top view (boxes: footholds)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(result: dict, out_dir: Path, robot: RobotConfig, scale: float,
                  name: str = "lipm_walk") -> None:
    """Writes ``log.npz``, ``<name>.png`` and ``summary.json`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out_dir / "log.npz", **result["log"])
    plot_lipm_walk(result["log"], robot, scale, out_dir / f"{name}.png")
    with open(out_dir / "summary.json", "w") as stream:
        json.dump(result["summary"], stream, indent=2)


# ---------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.validation import (
        finite_float_arg,
        nonnegative_float_arg,
        nonnegative_int_arg,
        positive_float_arg,
    )

    parser.add_argument("--duration", type=positive_float_arg, default=10.0,
                        help="simulated time, s")
    parser.add_argument("--velocity", type=finite_float_arg, nargs=2, default=(0.0, 0.0),
                        metavar=("VX", "VY"), help="commanded CoM velocity, m/s")
    parser.add_argument("--push-force", type=nonnegative_float_arg, default=0.0,
                        help="push magnitude, N")
    parser.add_argument("--push-start", type=nonnegative_float_arg, default=2.7,
                        help="push onset, s")
    parser.add_argument("--push-duration", type=nonnegative_float_arg, default=0.1,
                        help="push length, s")
    parser.add_argument("--push-direction", type=finite_float_arg, nargs="+",
                        default=[1.0, 0.0],
                        metavar="D", help="push direction, 2 or 3 components (world)")
    parser.add_argument("--wall", type=finite_float_arg, nargs=3, default=None,
                        metavar=("NX", "NY", "OFFSET"),
                        help="no-step half-plane: footstep centres p keep n . p >= OFFSET (m)")
    parser.add_argument("--reach-delay-steps", type=nonnegative_int_arg, default=4,
                        help="N_D: slack is zero for the first N_D MPC steps")
    parser.add_argument("--solver", choices=("daqp", "osqp"), default="daqp")
    parser.add_argument("--out", type=Path, default=Path("out/lipm_walk"))


def config_from_args(args):
    """(mpc, push, half_planes) from the parsed arguments (validated; errors name the flag)."""
    mpc = MpcConfig(solver=args.solver).validate()
    if len(args.push_direction) not in (2, 3):
        raise ConfigError(f"--push-direction {args.push_direction!r} takes 2 or 3 components")
    if math.hypot(*args.push_direction) < 1e-9:
        raise ConfigError(f"--push-direction {args.push_direction!r} must be a non-zero vector")
    check_push_window(args.push_force, args.push_start, args.push_duration, args.duration)
    if args.reach_delay_steps >= mpc.horizon_steps:
        raise ConfigError(f"--reach-delay-steps {args.reach_delay_steps!r} must be < the "
                          f"horizon, {mpc.horizon_steps} MPC steps")
    if args.wall is not None and math.hypot(args.wall[0], args.wall[1]) < 1e-9:
        raise ConfigError(f"--wall {args.wall!r}: the normal (NX, NY) must be non-zero")
    push = PushConfig(force_n=args.push_force, start_s=args.push_start,
                      duration_s=args.push_duration,
                      direction=list(args.push_direction)).validate()
    half_planes = []
    if args.wall is not None:
        half_planes.append(NoStepHalfPlane(normal_xy=(args.wall[0], args.wall[1]),
                                           offset_m=args.wall[2]))
    return mpc, push, half_planes


def run(args) -> int:
    mpc, push, half_planes = config_from_args(args)
    robot = RobotConfig()
    result = run_lipm_walk(
        duration_s=args.duration, mpc=mpc, push=push, velocity_xy=args.velocity,
        no_step_half_planes=half_planes, reach_delay_steps=args.reach_delay_steps,
        progress=True,
    )
    write_outputs(result, args.out, robot, mpc.support_polygon_scale)
    summary = result["summary"]
    print(json.dumps(summary, indent=2))
    print(f"wrote {args.out}/log.npz, lipm_walk.png, summary.json")
    return 1 if summary["fell"] else 0
