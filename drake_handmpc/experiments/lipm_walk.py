"""Stage-1 MPC walking the reduced LIPM plant, with an optional push and no-step wall.

``drake-handmpc lipm-walk`` writes into ``--out DIR``: ``log.npz`` (CoM, ZMP,
feet, push over time; every MPC plan's slack and solve time), ``lipm_walk.png``
(CoM, ZMP, footholds and support polygons over time, and a top view) and
``summary.json`` (``fell``, ``fall_time_s``, ``fall_reason``, ``max_zmp_violation_m``,
``max_slack_m``, ``mpc_failures``, ``mpc_solve_ms_median``, ..., and ``warnings``: a
sentence when MPC solves failed, also printed on stderr) and ``run.json``.

A fall is the :class:`~drake_handmpc.stations.lipm_plant.LipmPlant` latched criterion; the
run stops ``falls.FALL_STOP_MARGIN_S`` after it, and the summary's metrics are computed up
to the fall time.

Library use: :func:`lipm_walk_scenario` is the shipped ``lipm_walk`` scenario (plant
``lipm``, task ``walk``) with the command's settings;
:func:`drake_handmpc.running.reduced_loop.add_lipm_walk` adds its station and walking stack to a
``DiagramBuilder``; :func:`build_lipm_walk_diagram` builds it with loggers;
:func:`run_lipm_walk` simulates and returns the log and the summary.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from drake_handmpc.core.config import GaitConfig, MpcConfig, PushConfig, RobotConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import check_push_window
from drake_handmpc.running.reduced_loop import add_lipm_walk
from drake_handmpc.walking.plan import NoStepHalfPlane

MAX_WALL_OFFSET_M = 100.0
"""The farthest a ``--wall`` half-plane may lie from the origin, in meters."""


LIPM_WALK_LOGGED = ("com_state", "zmp", "com_desired", "foot_state", "fallen", "push_force")
"""The signals ``lipm-walk`` logs every ``simulation.log_period_s``, by port name."""


def lipm_walk_scenario(duration_s: float = 10.0, robot: RobotConfig | None = None,
                       gait: GaitConfig | None = None, mpc: MpcConfig | None = None,
                       push: PushConfig | None = None, velocity_xy=(0.0, 0.0),
                       no_step_half_planes=()):
    """The shipped ``lipm_walk`` scenario with these settings: each no-step half-plane
    becomes a ``no_step_line`` surface (``n . p >= offset``, the normal as given)."""
    from drake_handmpc.environment import NoStepLineConfig
    from drake_handmpc.running.reduced_loop import shipped_scenario_with

    lines = [NoStepLineConfig(name=f"no_step_line_{index}",
                              normal_xy=[float(v) for v in plane.normal_xy],
                              offset_m=float(plane.offset_m))
             for index, plane in enumerate(no_step_half_planes)]
    return shipped_scenario_with(
        "lipm_walk", duration_s=duration_s, surfaces=lines,
        walk_velocity_mps=[float(v) for v in velocity_xy], robot=robot, gait=gait, mpc=mpc,
        push=push)


def logged_signals(loggers: dict, root_context) -> dict:
    """``{"times_s": (T,), name: (T, n)}`` from named VectorLogSinks sampled at one period."""
    log = {}
    for name, logger in loggers.items():
        data = logger.FindLog(root_context)
        log["times_s"] = data.sample_times().copy()
        log[name] = data.data().T.copy()
    return log


def build_lipm_walk_diagram(scenario, reach_delay_steps: int = 4):
    """Builds the closed loop of :func:`add_lipm_walk` with loggers; returns (diagram, handles).

    Loggers (``handles.loggers``, sampled every ``simulation.log_period_s``): ``com_state``
    (6), ``zmp`` (2), ``com_desired`` (9), ``foot_state`` (6), ``fallen`` (1),
    ``push_force`` (3).
    """
    from pydrake.systems.framework import DiagramBuilder

    from drake_handmpc.running.stacks import LoggedSignal, add_loggers

    builder = DiagramBuilder()
    handles = add_lipm_walk(builder, scenario, reach_delay_steps=reach_delay_steps)
    station = handles.station.diagram
    ports = {name: station.GetOutputPort(name)
             for name in ("com_state", "zmp", "foot_state", "fallen", "push_force")}
    ports["com_desired"] = handles.walking_mpc.get_com_desired_output_port()
    table = [LoggedSignal(name, name, 0) for name in LIPM_WALK_LOGGED]
    handles.loggers.update(add_loggers(builder, table, ports, scenario.simulation.log_period_s))
    diagram = builder.Build()
    return diagram, handles


def conservative_violation(zmp_xy, foot_state, robot: RobotConfig, scale: float) -> np.ndarray:
    """(T,) distance (m) of each logged ZMP from the conservative support region.

    The region is the convex hull of the foot boxes of the feet on the ground,
    each scaled by ``scale`` about its centre (in single support: the stance
    foot's conservative box).
    """
    from drake_handmpc.stations.lipm_plant import distance_to_polygon, support_polygon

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
    scenario=None,
) -> dict:
    """Simulates the reduced walk of :func:`lipm_walk_scenario` with these settings (or
    ``scenario``, a ``plant: lipm``, ``task: walk`` scenario, in their place) for its
    ``simulation.duration_s``; returns log and summary.

    Returns:
        dict with ``summary`` (the summary.json content) and ``log`` (arrays:
        ``times_s``, ``com_state``, ``zmp``, ``com_desired``, ``foot_state``,
        ``fallen``, ``push_force``, ``zmp_violation_m``; per MPC tick
        ``plan_times_s``, ``plan_slack`` (K, N, 2), ``plan_solve_ms``,
        ``plan_failed``, ``footsteps`` (landed, (M, 3): touchdown time, x, y)),
        and ``plans`` (the list of WalkingPlan).
    """
    from pydrake.systems.analysis import Simulator

    from drake_handmpc.running.reduced_loop import configure_integrator
    from drake_handmpc.running.simulation import run_loop
    from drake_handmpc.stations.falls import stop_at_fall

    if scenario is None:
        scenario = lipm_walk_scenario(duration_s, robot, gait, mpc, push, velocity_xy,
                                      no_step_half_planes)
    scenario = scenario.validate()
    if scenario.task != "walk":
        raise ConfigError(f"task={scenario.task!r}: run_lipm_walk runs task 'walk'")
    mpc, duration_s = scenario.mpc, scenario.simulation.duration_s
    velocity_xy = scenario.walk_velocity_mps
    diagram, handles = build_lipm_walk_diagram(scenario, reach_delay_steps)
    robot = handles.robot
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    mpc_system = handles.walking_mpc
    mpc_context = mpc_system.GetMyContextFromRoot(root)
    plant = handles.plant
    plant_context = plant.GetMyContextFromRoot(root)
    configure_integrator(simulator)
    fall_stop = stop_at_fall(simulator, plant)
    plan_list, wall_time, error = run_loop(
        simulator, duration_s, mpc.period_s, fall_stop, walking_mpc=mpc_system,
        label="lipm-walk", progress=progress)
    if error:
        raise RuntimeError(error)
    end_time = root.get_time()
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
                landed[round(step.touchdown_time_s / mpc.period_s)] = step
    log["footsteps"] = np.array(
        [[s.touchdown_time_s, *s.position_xy] for _, s in sorted(landed.items())]
    ).reshape(-1, 3)
    # Metrics up to the fall (the run goes on FALL_STOP_MARGIN_S past it).
    fell = fall_stop.fall_time_s is not None
    judged_until = fall_stop.fall_time_s if fell else end_time
    judged = log["times_s"] <= judged_until + 1e-9
    planned = log["plan_times_s"] <= judged_until + 1e-9
    solved = log["plan_solve_ms"][planned & ~log["plan_failed"]]
    com_judged = log["com_state"][judged] if np.any(judged) else log["com_state"][:1]
    summary = {
        "command": "lipm-walk",
        "fell": fell,
        "fall_time_s": float(fall_stop.fall_time_s) if fell else None,
        "fall_reason": plant.fall_reason(plant_context) if fell else None,
        "sim_time_s": float(end_time),
        "wall_time_s": float(wall_time),
        "duration_s": float(duration_s),
        "max_zmp_violation_m": float(np.max(log["zmp_violation_m"][judged])),
        "max_slack_m": (float(np.max(np.abs(log["plan_slack"][planned])))
                        if np.any(planned) else None),
        "mpc_failures": int(mpc_system.failure_count(mpc_context)),
        "mpc_solves": int(mpc_system.solve_count(mpc_context)),
        "mpc_solve_ms_median": float(np.median(solved)) if solved.size else None,
        "mpc_solve_ms_p90": float(np.percentile(solved, 90)) if solved.size else None,
        "solver": getattr(mpc, "solver", None),  # the LIPM MPC's QP back end
        "reach_delay_steps": int(reach_delay_steps),
        "velocity_command_mps": [float(v) for v in velocity_xy],
        "final_com_xy_m": [float(v) for v in com_judged[-1, :2]],
        "footsteps_landed": int(np.sum(log["footsteps"][:, 0] <= judged_until + 1e-9)),
    }
    summary["warnings"] = solve_warnings(summary["mpc_failures"], summary["mpc_solves"])
    return {"summary": summary, "log": log, "plans": plan_list}


def solve_warnings(failures: int, solves: int) -> list[str]:
    """The summary's ``warnings``: a sentence when MPC solves failed (each failed tick
    re-used the previous plan, shifted), empty when none did."""
    if solves and failures >= solves:
        return [f"every one of the {solves} MPC solves failed: the robot followed no plan "
                "of its own (check the command and the configuration)"]
    if failures:
        return [f"{failures} of {solves} MPC solves failed (each re-used the previous plan)"]
    return []


def support_bounds(feet: np.ndarray, axis: int, half_m: float, scale: float):
    """The support interval along world ``axis`` (0: x, 1: y) per logged sample, of the
    real feet and of the conservative polygon scaled by ``scale``: ``(lo, hi, lo_c, hi_c)``
    in m (+-inf where no foot is down). ``feet`` is the logged ``foot_state`` (N, 6),
    ``half_m`` the half foot size along ``axis``, m."""
    lo = np.full(len(feet), np.inf)
    hi = np.full(len(feet), -np.inf)
    lo_c, hi_c = lo.copy(), hi.copy()
    for foot in range(2):
        down = feet[:, 4 + foot] > 0.5
        center = feet[:, 2 * foot + axis]
        lo = np.where(down, np.minimum(lo, center - half_m), lo)
        hi = np.where(down, np.maximum(hi, center + half_m), hi)
        lo_c = np.where(down, np.minimum(lo_c, center - scale * half_m), lo_c)
        hi_c = np.where(down, np.maximum(hi_c, center + scale * half_m), hi_c)
    return lo, hi, lo_c, hi_c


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
        lo, hi, lo_c, hi_c = support_bounds(feet, axis, half[axis], scale)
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


LOG_COLUMN_NAMES = {
    "column_names_com_state": ("com_x_m", "com_y_m", "com_z_m", "com_vx_mps", "com_vy_mps",
                               "com_vz_mps"),
    "column_names_zmp": ("zmp_x_m", "zmp_y_m"),
    "column_names_com_desired": ("x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps",
                                 "ax_mps2", "ay_mps2", "az_mps2"),
    "column_names_foot_state": ("left_x_m", "left_y_m", "right_x_m", "right_y_m",
                                "left_down", "right_down"),
    "column_names_push_force": ("fx_n", "fy_n", "fz_n"),
    "column_names_footsteps": ("touchdown_s", "x_m", "y_m"),
}
"""The column names of ``log.npz``'s arrays (stored in it as ``column_names_<array>``)."""


def write_outputs(result: dict, out_dir: Path, robot: RobotConfig, scale: float,
                  name: str = "lipm_walk") -> None:
    """Writes ``log.npz`` (with its signal and column names; the whole run, to its stop),
    ``<name>.png`` (up to the fall) and ``summary.json`` into ``out_dir``."""
    from drake_handmpc.running.run_folder import cut_log_at, save_log_npz, write_summary

    out_dir.mkdir(parents=True, exist_ok=True)
    names = {key: value for key, value in LOG_COLUMN_NAMES.items()
             if key.removeprefix("column_names_") in result["log"]}
    save_log_npz(out_dir / "log.npz", result["log"], names=names)
    plot_lipm_walk(cut_log_at(result["log"], result["summary"]["fall_time_s"]), robot, scale,
                   out_dir / f"{name}.png")
    write_summary(out_dir, result["summary"])


# ---------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.core.validation import (
        finite_float_arg,
        nonnegative_float_arg,
        nonnegative_int_arg,
        positive_float_arg,
    )

    parser.add_argument("--duration", type=positive_float_arg, default=10.0,
                        help="simulated time, s")
    parser.add_argument("--velocity", type=finite_float_arg, nargs=2, default=(0.0, 0.0),
                        metavar=("VX", "VY"),
                        help="commanded CoM velocity, m/s (at most what the footstep limits "
                             "allow: 0.273 forward, 0.114 sideways)")
    parser.add_argument("--push-force", type=nonnegative_float_arg, default=0.0,
                        help="push magnitude, N (<= 10000)")
    parser.add_argument("--push-start", type=nonnegative_float_arg, default=2.7,
                        help="push onset, s")
    parser.add_argument("--push-duration", type=nonnegative_float_arg, default=0.1,
                        help="push length, s")
    parser.add_argument("--push-direction", type=finite_float_arg, nargs="+",
                        default=None, metavar="D",
                        help="push direction, 2 or 3 components (world; default +x); only "
                             "with --push-force")
    parser.add_argument("--wall", type=finite_float_arg, nargs=3, default=None,
                        metavar=("NX", "NY", "OFFSET"),
                        help="no-step half-plane: footstep centres p keep n . p >= OFFSET (m, "
                             "|OFFSET| <= 100)")
    parser.add_argument("--reach-delay-steps", type=nonnegative_int_arg, default=4,
                        help="N_D: slack is zero for the first N_D MPC steps")
    parser.add_argument("--solver", choices=("daqp", "osqp"), default="daqp")
    parser.add_argument("--out", type=Path, default=Path("out/lipm_walk"))
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def config_from_args(args):
    """(mpc, push, half_planes) from the parsed arguments (validated; errors name the flag)."""
    from drake_handmpc.core.config import MAX_PUSH_FORCE_N, check_walking_velocity

    mpc = MpcConfig(solver=args.solver).validate()
    check_walking_velocity("--velocity", args.velocity, GaitConfig())
    if args.push_force > MAX_PUSH_FORCE_N:
        raise ConfigError(f"--push-force {args.push_force!r} must be <= {MAX_PUSH_FORCE_N:g} N")
    if args.push_direction is not None and args.push_force == 0.0:
        raise ConfigError(f"--push-direction {args.push_direction!r} has no effect without "
                          "--push-force")
    if args.push_direction is None:
        args.push_direction = [1.0, 0.0]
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
    if args.wall is not None and abs(args.wall[2]) > MAX_WALL_OFFSET_M:
        raise ConfigError(f"--wall {args.wall!r}: |OFFSET| = {abs(args.wall[2]):g} m must be "
                          f"<= {MAX_WALL_OFFSET_M:g} m (the robot starts at the origin)")
    push = PushConfig(force_n=args.push_force, start_s=args.push_start,
                      duration_s=args.push_duration,
                      direction=list(args.push_direction)).validate()
    half_planes = []
    if args.wall is not None:
        half_planes.append(NoStepHalfPlane(normal_xy=(args.wall[0], args.wall[1]),
                                           offset_m=args.wall[2]))
    return mpc, push, half_planes


def run(args) -> int:
    from drake_handmpc.running import run_folder

    run_folder.start_run(args)
    mpc, push, half_planes = config_from_args(args)
    robot = RobotConfig()
    result = run_lipm_walk(
        duration_s=args.duration, mpc=mpc, push=push, velocity_xy=args.velocity,
        no_step_half_planes=half_planes, reach_delay_steps=args.reach_delay_steps,
        progress=not args.no_progress,
    )
    write_outputs(result, args.out, robot, mpc.support_polygon_scale)
    summary = result["summary"]
    # The reduced closed loop draws no random numbers: no seed. A fall is a result: exit 0.
    run_folder.write_run_json(args.out, args, seed=None, exit_code=run_folder.EXIT_OK)
    print(json.dumps(summary, indent=2))
    for warning in summary["warnings"]:
        print(f"lipm-walk: warning: {warning}", file=sys.stderr)
    print(f"wrote {args.out}/log.npz, lipm_walk.png, summary.json, run.json")
    return run_folder.EXIT_OK
