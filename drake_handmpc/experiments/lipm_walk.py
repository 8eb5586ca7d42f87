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
``lipm``, task ``walk``) with the command's settings, and :func:`run_lipm_walk` runs it
through :func:`drake_handmpc.running.simulation.simulate` (the one run path of both plants)
and returns the log and the summary. The command passes its flags to the scenario as
scenario text (``FLAG_FIELDS``), so N_D is the scenario's ``walk_reach_delay_steps`` and
the solver its ``mpc.solver``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from drake_handmpc.core.config import GaitConfig, PushConfig, RobotConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.validation import check_push_window

MAX_WALL_OFFSET_M = 100.0
"""The farthest a ``--wall`` half-plane may lie from the origin, in meters."""


LIPM_WALK_LOGGED = ("com_state", "zmp", "com_desired", "foot_state", "fallen", "push_force")
"""The signals ``lipm-walk`` logs every ``simulation.log_period_s``, by port name."""


def lipm_walk_scenario(duration_s: float = 10.0, robot: RobotConfig | None = None,
                       gait: GaitConfig | None = None, mpc=None,
                       push: PushConfig | None = None, velocity_xy=(0.0, 0.0),
                       no_step_half_planes=(), reach_delay_steps: int | None = None):
    """The shipped ``lipm_walk`` scenario with these settings (None: the scenario's): each
    no-step half-plane becomes a ``no_step_line`` surface (``n . p >= offset``, the normal
    as given); ``reach_delay_steps`` sets ``walk_reach_delay_steps`` (N_D)."""
    from drake_handmpc.environment import NoStepLineConfig
    from drake_handmpc.running.reduced_loop import shipped_scenario_with

    lines = [NoStepLineConfig(name=f"no_step_line_{index}",
                              normal_xy=[float(v) for v in plane.normal_xy],
                              offset_m=float(plane.offset_m))
             for index, plane in enumerate(no_step_half_planes)]
    return shipped_scenario_with(
        "lipm_walk", duration_s=duration_s, surfaces=lines,
        walk_velocity_mps=[float(v) for v in velocity_xy], robot=robot, gait=gait, mpc=mpc,
        push=push, walk_reach_delay_steps=reach_delay_steps)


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
    mpc=None,
    push: PushConfig | None = None,
    velocity_xy=(0.0, 0.0),
    no_step_half_planes=(),
    reach_delay_steps: int | None = None,
    progress: bool = False,
    scenario=None,
) -> dict:
    """Simulates the reduced walk of :func:`lipm_walk_scenario` with these settings (or
    ``scenario``, a ``plant: lipm``, ``task: walk`` scenario, in their place) through
    :func:`drake_handmpc.running.simulation.simulate`; returns log and summary.

    Returns:
        dict with ``summary`` (the summary.json content), ``log`` (arrays:
        ``times_s``, ``com_state``, ``zmp``, ``com_desired``, ``foot_state``,
        ``fallen``, ``push_force``, ``zmp_violation_m``; per MPC tick
        ``plan_times_s``, ``plan_slack`` (K, N, 2), ``plan_solve_ms``,
        ``plan_failed``, ``footsteps`` (landed, (M, 3): touchdown time, x, y)),
        ``plans`` (the list of WalkingPlan) and ``simulation_log`` (the
        :class:`~drake_handmpc.running.run_log.SimulationLog` they come from).
    """
    from drake_handmpc.running.reduced_loop import reduced_robot
    from drake_handmpc.running.simulation import simulate

    if scenario is None:
        scenario = lipm_walk_scenario(duration_s, robot, gait, mpc, push, velocity_xy,
                                      no_step_half_planes, reach_delay_steps)
    scenario = scenario.validate()
    if scenario.plant != "lipm" or scenario.task != "walk":
        raise ConfigError(f"plant={scenario.plant!r}, task={scenario.task!r}: run_lipm_walk "
                          "runs plant 'lipm', task 'walk'")
    run = simulate(scenario, progress=progress)
    if run.error:
        raise RuntimeError(run.error)
    robot = reduced_robot(scenario)
    mpc, duration_s = scenario.mpc, scenario.simulation.duration_s
    log = {"times_s": run.times_s, "com_state": run.com, "zmp": run.zmp,
           "com_desired": run.com_desired, "foot_state": run.foot_state, "fallen": run.fallen,
           "push_force": run.push_force}
    log["zmp_violation_m"] = conservative_violation(
        log["zmp"], log["foot_state"], robot, mpc.support_polygon_scale
    )
    for name in ("plan_times_s", "plan_slack", "plan_solve_ms", "plan_failed"):
        log[name] = getattr(run, name)
    log["footsteps"] = landed_footsteps(run.plans, duration_s, mpc.period_s)
    # Metrics up to the fall (the run goes on FALL_STOP_MARGIN_S past it).
    fell = bool(run.fell)
    judged_until = run.fall_time_s if fell else run.sim_time_s
    judged = log["times_s"] <= judged_until + 1e-9
    planned = log["plan_times_s"] <= judged_until + 1e-9
    solved = log["plan_solve_ms"][planned & ~log["plan_failed"]]
    com_judged = log["com_state"][judged] if np.any(judged) else log["com_state"][:1]
    summary = {
        "command": "lipm-walk",
        "fell": fell,
        "fall_time_s": float(run.fall_time_s) if fell else None,
        "fall_reason": run.fall_reason if fell else None,
        "sim_time_s": float(run.sim_time_s),
        "wall_time_s": float(run.wall_time_s),
        "duration_s": float(duration_s),
        "max_zmp_violation_m": float(np.max(log["zmp_violation_m"][judged])),
        "max_slack_m": (float(np.max(np.abs(log["plan_slack"][planned])))
                        if np.any(planned) else None),
        "mpc_failures": int(run.mpc_failures),
        "mpc_solves": int(run.mpc_solves),
        "mpc_solve_ms_median": float(np.median(solved)) if solved.size else None,
        "mpc_solve_ms_p90": float(np.percentile(solved, 90)) if solved.size else None,
        **mpc.summary_keys(),  # the Stage-1 planner's own keys (the LIPM MPC: its QP solver)
        "reach_delay_steps": int(scenario.walk_reach_delay_steps),
        "velocity_command_mps": [float(v) for v in scenario.walk_velocity_mps],
        "final_com_xy_m": [float(v) for v in com_judged[-1, :2]],
        "footsteps_landed": int(np.sum(log["footsteps"][:, 0] <= judged_until + 1e-9)),
    }
    summary["warnings"] = solve_warnings(summary["mpc_failures"], summary["mpc_solves"])
    return {"summary": summary, "log": log, "plans": run.plans, "simulation_log": run}


def landed_footsteps(plans, duration_s: float, period_s: float) -> np.ndarray:
    """(M, 3) [touchdown_s, x_m, y_m] of the footsteps the plans put down by
    ``duration_s``, one per touchdown tick (the latest plan's), in time order."""
    landed = {}
    for plan in plans:
        for step in plan.footsteps:
            if step.touchdown_time_s <= duration_s + 1e-9:
                landed[round(step.touchdown_time_s / period_s)] = step
    return np.array(
        [[s.touchdown_time_s, *s.position_xy] for _, s in sorted(landed.items())]
    ).reshape(-1, 3)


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
FLAG_FIELDS = {
    "--duration": "simulation.duration_s", "--velocity": "walk_velocity_mps",
    "--push-force": "push.force_n", "--push-start": "push.start_s",
    "--push-duration": "push.duration_s", "--push-direction": "push.direction",
    "--reach-delay-steps": "walk_reach_delay_steps", "--solver": "mpc.solver",
}
"""The field of the ``lipm_walk`` scenario each flag sets (``--wall`` adds a
``no_step_line`` surface); the command passes the flags as scenario text."""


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
    parser.add_argument("--reach-delay-steps", type=nonnegative_int_arg, default=None,
                        help="N_D: slack is zero for the first N_D MPC steps (the scenario's "
                             "walk_reach_delay_steps; default: the scenario's, 4)")
    parser.add_argument("--solver", default=None,
                        help="the Stage-1 MPC's QP back end, daqp or osqp (mpc.solver; "
                             "default: the scenario's, daqp)")
    parser.add_argument("--out", type=Path, default=Path("out/lipm_walk"))
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _flag_values(args) -> dict:
    """``{flag: value}`` of the FLAG_FIELDS flags that were given (not None)."""
    values = {flag: getattr(args, flag.removeprefix("--").replace("-", "_"))
              for flag in FLAG_FIELDS}
    return {flag: value for flag, value in values.items() if value is not None}


def scenario_text(values: dict, surfaces=()) -> str:
    """The scenario text (JSON, a YAML subset) that sets each flag's field of FLAG_FIELDS
    to its value (``values``: flag -> value), with ``surfaces`` (mappings) when given."""
    patch: dict = {}
    for flag, value in values.items():
        *parents, leaf = FLAG_FIELDS[flag].split(".")
        node = patch
        for key in parents:
            node = node.setdefault(key, {})
        node[leaf] = list(value) if isinstance(value, (list, tuple)) else value
    if surfaces:
        patch["surfaces"] = list(surfaces)
    return json.dumps(patch)


def scenario_from_args(args):
    """The shipped ``lipm_walk`` scenario with the flags given as scenario text; validated
    (errors name the flag)."""
    from drake_handmpc.core.config import MAX_PUSH_FORCE_N
    from drake_handmpc.scenarios.scenario import load_scenario

    if args.push_force > MAX_PUSH_FORCE_N:
        raise ConfigError(f"--push-force {args.push_force!r} must be <= {MAX_PUSH_FORCE_N:g} N")
    if args.push_direction is not None and args.push_force == 0.0:
        raise ConfigError(f"--push-direction {args.push_direction!r} has no effect without "
                          "--push-force")
    if args.push_direction is not None:
        if len(args.push_direction) not in (2, 3):
            raise ConfigError(f"--push-direction {args.push_direction!r} takes 2 or 3 "
                              "components")
        if math.hypot(*args.push_direction) < 1e-9:
            raise ConfigError(f"--push-direction {args.push_direction!r} must be a non-zero "
                              "vector")
    check_push_window(args.push_force, args.push_start, args.push_duration, args.duration)
    surfaces = []
    if args.wall is not None:
        if math.hypot(args.wall[0], args.wall[1]) < 1e-9:
            raise ConfigError(f"--wall {args.wall!r}: the normal (NX, NY) must be non-zero")
        if abs(args.wall[2]) > MAX_WALL_OFFSET_M:
            raise ConfigError(f"--wall {args.wall!r}: |OFFSET| = {abs(args.wall[2]):g} m must "
                              f"be <= {MAX_WALL_OFFSET_M:g} m (the robot starts at the origin)")
        surfaces.append({"kind": "no_step_line", "name": "no_step_line_0",
                         "normal_xy": [float(args.wall[0]), float(args.wall[1])],
                         "offset_m": float(args.wall[2])})
    values = _flag_values(args)
    try:
        return load_scenario(None, "lipm_walk", scenario_text(values, surfaces))
    except ConfigError as error:
        named = [flag for flag in values if FLAG_FIELDS[flag] in str(error)]
        if not named:
            raise
        shown = " ".join(f"{flag} {values[flag]!r}" for flag in named)
        raise ConfigError(f"{shown}: {error}") from None


def run(args) -> int:
    from drake_handmpc.running import run_folder

    run_folder.start_run(args)
    scenario = scenario_from_args(args)
    result = run_lipm_walk(scenario=scenario, progress=not args.no_progress)
    write_outputs(result, args.out, scenario.robot, scenario.mpc.support_polygon_scale)
    summary = result["summary"]
    # The reduced closed loop draws no random numbers: no seed. A fall is a result: exit 0.
    run_folder.write_run_json(args.out, args, seed=None, exit_code=run_folder.EXIT_OK)
    print(json.dumps(summary, indent=2))
    for warning in summary["warnings"]:
        print(f"lipm-walk: warning: {warning}", file=sys.stderr)
    print(f"wrote {args.out}/log.npz, lipm_walk.png, summary.json, run.json")
    return run_folder.EXIT_OK
