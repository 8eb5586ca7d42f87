"""``drake-handmpc demo``: the main job. The humanoid walks in place next to a wall, is
pushed toward it, picks a hand contact with the MIQP, reaches, leans on the wall with the
force the contact QP asks for, and recovers; ``--no-hand`` runs the same push with the
hand disabled (stepping alone).

Writes into ``--out DIR`` (default ``out/demo``, ``out/demo_no_hand`` with ``--no-hand``):
``log.npz`` (every logged signal, :class:`~drake_handmpc.running.run_log.SimulationLog`),
``summary.json`` (``fell``, ``chosen_contact``, ``contact_time_s``, ``max_hand_force_n``,
``hand_force_rms_error_n``, ``real_time_factor`` and more, see
:mod:`drake_handmpc.running.closed_loop`), ``fig5.png`` (in the spirit of the paper's Fig. 5:
the push, the commanded and measured hand force, the CoM and the ZMP against the support
polygon and its hand-shifted copy), ``com_tracking.png``, ``footsteps.png``, and
``demo.mp4`` and ``demo.gif`` (the logged poses replayed through Drake's offscreen
renderer at 1280 x 720, see :mod:`drake_handmpc.rendering.render`; without EGL, one line says so
and ``demo.gif`` is the 2-D animation of :mod:`drake_handmpc.rendering.animation`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

DEFAULT_FPS = 10.0
"""Frame rate of demo.mp4, frames per second (demo.gif: every second frame, 5 per
second; a GIF's frame delay is a whole number of centiseconds, so 10 / 2 is exact)."""
MAX_FPS = 60.0
"""The highest --fps accepted, frames per second (each frame is a 1280 x 720 render)."""
FLAG_FIELDS = {"--duration": "simulation.duration_s", "--no-hand": "hand_enabled"}
"""The scenario field each flag sets (a flag and ``--set`` for one field are refused)."""
STANCE_HEIGHT_M = 0.005
"""A sole lower than this above the ground counts as a stance foot, in meters."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.core.validation import positive_float_arg
    from drake_handmpc.scenarios.scenario import add_scenario_arguments

    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default out/demo, or out/demo_no_hand)")
    parser.add_argument("--no-hand", action="store_true",
                        help="disable the hand contact: the same push, stepping alone")
    add_scenario_arguments(parser, "a scenario YAML file (default: the shipped 'default')",
                           "{push: {force_n: 120}}", FLAG_FIELDS)
    parser.add_argument("--duration", type=positive_float_arg, default=None,
                        help="simulated time in seconds (default: the scenario's); it must "
                             "reach 1 s past the push's end: a quick run is --duration 1.5 "
                             "--set '{push: {start_s: 0.4}}'")
    parser.add_argument("--fps", type=positive_float_arg, default=None,
                        help=f"demo.mp4 frame rate, frames per second (> 0 and <= {MAX_FPS:g}, "
                             "default 10; demo.gif every second frame, its delay rounded to "
                             "whole centiseconds)")
    parser.add_argument("--no-animation", action="store_true",
                        help="skip demo.mp4 and demo.gif")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")


def default_out(args) -> Path:
    """The output folder without ``--out``: ``out/demo``, or ``out/demo_no_hand``."""
    return Path("out") / ("demo_no_hand" if args.no_hand else "demo")


def make_scenario(*, scenario_file=None, scenario_name=None, overrides="{}", no_hand=False,
                  duration_s=None):
    """The validated demo Scenario (shipped ``default`` unless a file is given)."""
    from pydrake.common.yaml import yaml_load_typed

    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.scenarios.scenario import check_flags_against_set, load_scenario

    check_flags_against_set(overrides, {
        "--duration": (FLAG_FIELDS["--duration"], duration_s),
        "--no-hand": (FLAG_FIELDS["--no-hand"], True if no_hand else None)})
    if scenario_file is None:
        scenario = load_scenario(None, scenario_name or "default", overrides)
    else:
        scenario = load_scenario(scenario_file, scenario_name, overrides)
    if scenario.task != "demo":
        raise ConfigError(f"scenario {scenario.name!r} has task={scenario.task!r}; the demo "
                          "runs task 'demo'")
    if scenario.plant != "humanoid":
        raise ConfigError(f"scenario {scenario.name!r} has plant={scenario.plant!r}: the demo "
                          "runs the humanoid (the reduced model's push is lipm-push)")
    patch: dict = {}
    if no_hand:
        patch["hand_enabled"] = False
    if duration_s is not None:
        patch["simulation"] = {"duration_s": float(duration_s)}
    if patch:
        scenario = yaml_load_typed(schema=type(scenario), data=json.dumps(patch),
                                   defaults=scenario)
    return scenario.validate()


def zmp_traces(scenario, log) -> dict:
    """The CoM, the LIPM ZMP (eq. 4, planned CoM acceleration) and the ZMP with the
    measured hand force (eq. 3), (T, 2) each in meters; NaN where eq. 3 is undefined."""
    from drake_handmpc.core.lipm import zmp_lipm

    com = np.asarray(log.com[:, :3], dtype=float)
    cdd = np.asarray(log.com_desired[:, 6:8], dtype=float)
    z_lipm = zmp_lipm(com[:, :2], com[:, 2], cdd)
    force = np.nan_to_num(np.asarray(log.hand_force_measured, dtype=float))
    palm = np.asarray(log.palm_position, dtype=float)
    mass = scenario.robot.mass_kg
    g = 9.81
    denominator = mass * g - force[:, 2]
    z_hand = np.full_like(z_lipm, np.nan)
    ok = denominator > 1e-6
    # Paper eq. 3 on the rows where the feet carry weight.
    z_hand[ok] = (mass * g * com[ok, :2] - mass * com[ok, 2:3] * cdd[ok]
                  + palm[ok, 2:3] * force[ok, :2] - palm[ok, :2] * force[ok, 2:3]
                  ) / denominator[ok, None]
    return {"com": com[:, :2], "zmp_lipm": z_lipm, "zmp_hand": z_hand}


def support_bounds(scenario, log, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bound (T,) along world ``axis`` of the conservative support polygon
    (feet scaled by ``mpc.support_polygon_scale``) over the stance feet, in meters (NaN
    with no foot down)."""
    half = 0.5 * scenario.mpc.support_polygon_scale * (
        scenario.robot.foot_length_m if axis == 0 else scenario.robot.foot_width_m)
    soles = np.asarray(log.sole_positions, dtype=float)
    down = soles[:, :, 2] < STANCE_HEIGHT_M
    centre = soles[:, :, axis]
    low = np.where(down, centre - half, np.inf).min(axis=1)
    high = np.where(down, centre + half, -np.inf).max(axis=1)
    none = ~down.any(axis=1)
    low[none] = np.nan
    high[none] = np.nan
    return low, high


def write_fig5(scenario, log, summary: dict, path: Path) -> Path:
    """The Fig.-5-like figure: push, hand force, lateral CoM/ZMP with the support
    polygon and the polygon shifted by the hand (Delta Z = Z_hand - Z_lipm)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(log.times_s, dtype=float)
    push = np.asarray(scenario.push.force_vector(), dtype=float)
    in_push = (t >= scenario.push.start_s) & (t < scenario.push.start_s
                                             + scenario.push.duration_s)
    faces = scenario.environment().faces_W()
    face_normal = faces[0][1] if faces else np.array([0.0, 1.0, 0.0])
    # The lateral axis: the one the first surface's normal points along (y for the
    # default wall).
    axis_index = int(np.argmax(np.abs(face_normal[:2])))
    axis_name = "xy"[axis_index]
    verdict = (f"FELL at {summary['fall_time_s']:.2f} s" if summary["fell"]
               else "recovered" if summary.get("recovered_within_limits", True)
               else f"survived over the contact's limits ({summary.get('limit_reason')})")
    figure = plt.figure(figsize=(8, 11.5))
    grid = figure.add_gridspec(5, 1, height_ratios=[1, 1.4, 2, 0.8, 1.4])
    axes = [figure.add_subplot(grid[0])]
    axes += [figure.add_subplot(grid[k], sharex=axes[0]) for k in (1, 2, 3)]
    zoom = figure.add_subplot(grid[4])
    axes[0].plot(t, np.where(in_push, np.linalg.norm(push), 0.0), color="tab:purple")
    axes[0].set_ylabel("push [N]")
    axes[0].set_title(
        f"{scenario.name}: push {summary['push_force_n']:.0f} N x "
        f"{summary['push_duration_s']:.2f} s = {summary['push_impulse_ns']:.1f} N s, "
        f"hand {'on' if scenario.hand_enabled else 'off'}, "
        f"{verdict}")
    chosen = np.asarray(log.chosen_contact, dtype=float)
    normals = np.array([c.normal for c in scenario.contact_candidates()]).reshape(-1, 3)
    normal = np.zeros((len(t), 3))
    if chosen.size and normals.size:
        index = np.clip(np.round(chosen).astype(int), 0, len(normals) - 1)
        normal = np.where((chosen >= 0)[:, None], normals[index], 0.0)
    phase = np.asarray(log.contact_phase, dtype=float).reshape(-1, 2)
    commanded = phase[:, 1] if len(phase) == len(t) else None
    for label, data, style in (("planned", log.hand_force_desired, "--"),
                               ("measured (sensor)", log.hand_force_measured, "-"),
                               ("true (contact results)", log.hand_force_true, ":")):
        axes[1].plot(t, np.sum(np.nan_to_num(data) * normal, axis=1), style, label=label)
    if commanded is not None:
        axes[1].plot(t, commanded, color="tab:brown", lw=0.9, label="commanded (contact phase)")
    true = np.nan_to_num(log.hand_force_true)
    true_n = np.sum(true * normal, axis=1)
    tangential = np.linalg.norm(true - true_n[:, None] * normal, axis=1)
    axes[1].plot(t, tangential, color="0.5", lw=0.8, label="|tangential| (true)")
    axes[1].set_ylabel("hand normal force [N]")
    axes[1].legend(loc="upper left", fontsize=7)
    traces = zmp_traces(scenario, log)
    low, high = support_bounds(scenario, log, axis_index)
    shift = traces["zmp_hand"][:, axis_index] - traces["zmp_lipm"][:, axis_index]
    shift = np.where(np.isfinite(shift), shift, 0.0)
    # Two regions that overlap most of the time: the polygon filled, its shifted copy
    # hatched and outlined (two translucent fills would blend into one third colour).
    axes[2].fill_between(t, low, high, facecolor="tab:green", alpha=0.3, lw=0, step="mid",
                         label="support polygon (scaled)")
    # Z_hand = Z_lipm + Delta Z must lie in the polygon P, i.e. Z_lipm in P - Delta Z: the
    # region the LIPM ZMP may use with the hand.
    axes[2].fill_between(t, low - shift, high - shift, facecolor="none",
                         edgecolor="tab:orange", hatch="////", lw=0.0, step="mid",
                         label="polygon shifted by the hand (P - Delta Z)")
    for bound in (low - shift, high - shift):
        axes[2].step(t, bound, where="mid", color="tab:orange", lw=0.9)
    axes[2].plot(t, traces["com"][:, axis_index], "k", label="CoM")
    axes[2].plot(t, traces["zmp_lipm"][:, axis_index], color="tab:blue", lw=0.8,
                 label="ZMP, LIPM (eq. 4)")
    axes[2].plot(t, traces["zmp_hand"][:, axis_index], color="tab:red", lw=0.8,
                 label="ZMP with hand (eq. 3)")
    if faces:
        axes[2].axhline(float(faces[0][0][axis_index]), color="0.3", ls="--", lw=1,
                        label=f"{scenario.surfaces[0].kind} surface")
    axes[2].set_ylabel(f"{axis_name} [m]")
    axes[2].legend(loc="lower left", fontsize=7, ncol=2)
    axes[3].plot(t, log.hand_mode, drawstyle="steps-post", label="planner mode")
    touching = np.linalg.norm(true, axis=1) >= 1.0
    axes[3].plot(t, np.where(touching, 2.0, 0.0), color="tab:red", lw=0.8,
                 drawstyle="steps-post", label="hand touching (true force >= 1 N)")
    axes[3].set_yticks([0, 1, 2, 3], ["idle", "reach", "contact", "release"])
    axes[3].set_title(f"touches {summary.get('contact_onsets')}, planned contact episodes "
                      f"{summary.get('contact_episodes')}", fontsize=8)
    axes[3].legend(loc="upper left", fontsize=7)
    axes[3].set_xlabel("time [s]")
    # The touch, zoomed: the first planned contact's first 0.3 s.
    in_contact = np.flatnonzero(np.round(np.asarray(log.hand_mode)) == 2)
    if in_contact.size:
        t0 = float(t[in_contact[0]])
        window = (t >= t0 - 0.1) & (t <= t0 + 0.3)
        zoom.plot(t[window], np.sum(np.nan_to_num(log.hand_force_desired) * normal,
                                    axis=1)[window], "--", label="planned")
        if commanded is not None:
            zoom.plot(t[window], commanded[window], color="tab:brown", label="commanded")
        zoom.plot(t[window], np.sum(np.nan_to_num(log.hand_force_measured) * normal,
                                    axis=1)[window], lw=0.8, label="measured")
        zoom.plot(t[window], true_n[window], ":", label="true")
        zoom.set_title("the touch (first planned contact)", fontsize=8)
        zoom.legend(loc="upper left", fontsize=7)
    zoom.set_xlabel("time [s]")
    zoom.set_ylabel("normal force [N]")
    zoom.grid(True, alpha=0.3)
    for axis in axes:
        axis.grid(True, alpha=0.3)
        axis.axvspan(scenario.push.start_s, scenario.push.start_s + scenario.push.duration_s,
                     color="tab:purple", alpha=0.1)
        if summary["fell"]:
            axis.axvline(summary["fall_time_s"], color="tab:red", lw=1)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def write_outputs(scenario, result: dict, out: Path, *, animation: bool = True,
                  fps: float = DEFAULT_FPS, progress: bool = False) -> list[Path]:
    """log.npz (the whole run, to its stop), summary.json, scenario.yaml, the figures and
    the video (up to the fall) into ``out``; returns the paths."""
    from drake_handmpc.experiments import humanoid_runs

    out = Path(out)
    log = result["log"]
    summary = dict(humanoid_runs.summarize(log, "demo"))
    summary.update(result["summary"])
    paths = humanoid_runs.write_outputs(log, summary, out, scenario)
    judged = log.until_fall()
    paths.append(write_fig5(scenario, judged, summary, out / "fig5.png"))
    if animation:
        from drake_handmpc.rendering.render import write_demo_video

        paths.extend(write_demo_video(judged, scenario, out, fps=fps, gif_fps=0.5 * fps,
                                      progress=progress))
    return paths


def run(args) -> int:
    import time

    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.core.validation import require_output_dir
    from drake_handmpc.experiments import humanoid_runs
    from drake_handmpc.running import run_folder
    from drake_handmpc.running.closed_loop import run_closed_loop
    from drake_handmpc.scenarios.scenario import check_scenario_arguments

    if args.no_animation and args.fps is not None:
        raise ConfigError(f"--fps {args.fps!r} has no effect with --no-animation")
    if args.fps is not None and args.fps > MAX_FPS:
        raise ConfigError(f"--fps {args.fps!r} must be <= {MAX_FPS:g} frames per second")
    args.fps = DEFAULT_FPS if args.fps is None else args.fps
    check_scenario_arguments(args.scenario, args.scenario_name, args.overrides)
    require_output_dir("--out", args.out or Path("out") / ("demo_no_hand" if args.no_hand
                                                           else "demo"))
    run_folder.start_run(args)
    start = time.perf_counter()
    scenario = make_scenario(scenario_file=args.scenario, scenario_name=args.scenario_name,
                             overrides=args.overrides, no_hand=args.no_hand,
                             duration_s=args.duration)
    out = args.out or Path("out") / ("demo_no_hand" if args.no_hand else "demo")
    result = run_closed_loop(scenario, progress=not args.no_progress)
    paths = write_outputs(scenario, result, out, animation=not args.no_animation, fps=args.fps,
                          progress=not args.no_progress)
    summary = result["summary"]
    total = time.perf_counter() - start
    print(f"demo: scenario {scenario.name!r}, hand {'on' if scenario.hand_enabled else 'off'}, "
          f"push {summary['push_force_n']:.0f} N x {summary['push_duration_s']:.2f} s at "
          f"{summary['push_start_s']:.2f} s; {summary['sim_time_s']:.2f} s simulated in "
          f"{summary['wall_time_s']:.1f} s (real-time factor "
          f"{summary['real_time_factor']:.2f}), {total:.1f} s in all")
    humanoid_runs.print_summary(summary, (
        "fell", "fall_time_s", "fall_reason", "recovered_within_limits", "limit_reason",
        "chosen_contact", "contact_time_s",
        "contact_onsets", "contact_episodes", "max_hand_force_n", "max_planned_hand_force_n",
        "max_hand_normal_force_n", "max_planned_hand_normal_force_n", "hand_force_rms_error_n",
        "slip_fraction", "hand_normal_force_max_over_limit", "arm_surface_gap_min_m",
        "arm_clearance_ticks", "arm_clearance_dropped_ticks", "qp_failures", "mpc_failures"))
    # A fall is a result (exit 0, with or without the hand); a run the simulator aborted
    # did not complete (exit 1, its outputs written all the same).
    code = run_folder.exit_code_for(not summary["error"])
    paths.append(run_folder.write_run_json(out, args, seed=scenario.simulation.random_seed,
                                           exit_code=code))
    print(f"  wrote {len(paths)} files into {out}")
    return code
