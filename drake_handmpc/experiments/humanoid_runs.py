"""The humanoid demonstrations: ``stand``, ``walk`` and ``reach``.

Each runs a shipped scenario (or ``--scenario FILE``) on the MultibodyPlant humanoid under
the 1 kHz whole-body controller and writes into ``--out DIR`` (default ``out/<command>``):
``log.npz`` (every logged signal), ``com_tracking.png``, ``footsteps.png``,
``hand_force.png`` (reach) and ``summary.json`` with ``fell``, ``com_tracking_rms_m``,
``footstep_error_max_m``, ``hand_force_rms_error_n``, ``qp_failures`` and
``real_time_factor``.

The library part (:func:`make_scenario`, :func:`summarize`, :func:`write_outputs`) returns
data and prints nothing; :func:`run` prints the summary.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from drake_handmpc.core.errors import ConfigError

DEFAULT_SCENARIOS = {"stand": "stand", "walk": "walk_in_place", "reach": "reach"}
FLAG_FIELDS = {"--duration": "simulation.duration_s", "--velocity": "walk_velocity_mps",
               "--force": "reach.force_n", "--candidate": "reach.candidate"}
"""The scenario field each flag sets (a flag and ``--set`` for one field are refused)."""
COMMAND_FLAGS = {"stand": ("--duration",), "walk": ("--duration", "--velocity"),
                 "reach": ("--duration", "--force", "--candidate")}
# The footstep error is judged this long after touchdown, when the foot has settled, s.
TOUCHDOWN_SETTLE_S = 0.05
# Hand force tracking is judged this long after contact, s.
CONTACT_SETTLE_S = 0.3


def add_arguments(parser: argparse.ArgumentParser, name: str) -> None:
    """Options of the ``stand``, ``walk`` and ``reach`` subcommands."""
    from drake_handmpc.core.validation import (
        finite_float_arg,
        nonnegative_float_arg,
        positive_float_arg,
    )
    from drake_handmpc.scenarios.scenario import add_scenario_arguments

    parser.add_argument("--duration", type=positive_float_arg, default=None,
                        help="simulated time in seconds (default: the scenario's)")
    add_scenario_arguments(
        parser, f"a scenario YAML file (default: the shipped '{DEFAULT_SCENARIOS[name]}')",
        "{simulation: {random_seed: 3}}",
        {flag: path for flag, path in FLAG_FIELDS.items() if flag in COMMAND_FLAGS[name]})
    parser.add_argument("--out", type=Path, default=Path("out") / name,
                        help=f"output folder (default: out/{name})")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    if name == "walk":
        parser.add_argument("--velocity", type=finite_float_arg, nargs="+", default=None,
                            metavar="V", help="commanded CoM velocity vx [vy] in m/s "
                                              "(default: the scenario's, 0 = in place; at "
                                              "most what the gait's footstep limits allow, "
                                              "0.273 forward and 0.114 sideways by default)")
    if name == "reach":
        parser.add_argument("--force", type=nonnegative_float_arg, default=None,
                            help="commanded normal hand force in newtons (default 30)")
        parser.add_argument("--candidate", default=None,
                            help="name of the wall candidate to reach")
        parser.add_argument("--compare-modes", action="store_true",
                            help="run the paper's hand-force feedback law and the in-QP hand "
                                 "force (beyond the paper) on the same reach; write each run "
                                 "into a subfolder and hand_force_modes.png comparing them")
    parser.set_defaults(command_name=name)


def make_scenario(name: str, *, scenario_file=None, scenario_name=None, overrides="{}",
                  duration_s=None, velocity=None, force_n=None, candidate=None):
    """The validated Scenario a subcommand runs (the shipped default, then the options)."""
    from pydrake.common.yaml import yaml_load_typed

    from drake_handmpc.core.config import check_walking_velocity
    from drake_handmpc.scenarios.scenario import (
        check_flags_against_set,
        check_scenario_task,
        load_scenario,
    )

    if name not in DEFAULT_SCENARIOS:
        raise ConfigError(f"command {name!r} must be one of {sorted(DEFAULT_SCENARIOS)}")
    check_flags_against_set(overrides, {
        "--duration": (FLAG_FIELDS["--duration"], duration_s),
        "--velocity": (FLAG_FIELDS["--velocity"], velocity),
        "--force": (FLAG_FIELDS["--force"], force_n),
        "--candidate": (FLAG_FIELDS["--candidate"], candidate)})
    if scenario_file is None:
        scenario = load_scenario(None, scenario_name or DEFAULT_SCENARIOS[name], overrides)
    else:
        scenario = load_scenario(scenario_file, scenario_name, overrides)
    task = {"stand": "stand", "walk": "walk", "reach": "reach"}[name]
    check_scenario_task(scenario, task, name, scenario_file, scenario_name)
    if scenario.plant != "humanoid":
        raise ConfigError(f"scenario {scenario.name!r} has plant={scenario.plant!r}: {name} "
                          "runs the humanoid (the reduced model runs through lipm-push and "
                          "lipm-walk)")
    patch: dict = {"task": task}
    names = [c.name for c in scenario.contact_candidates()]
    if task == "reach" and candidate is not None and candidate not in names:
        raise ConfigError(f"--candidate {candidate!r} is on no surface; known: {names}")
    if task == "reach" and force_n is not None:
        target = (scenario.environment().find_candidate(candidate or scenario.reach.candidate)
                  if (candidate or scenario.reach.candidate)
                  else scenario.contact_candidates()[0])
        if float(force_n) > target.max_normal_force:
            raise ConfigError(f"--force {force_n!r} N is more than the candidate "
                              f"{target.name!r} takes (max_normal_force "
                              f"{target.max_normal_force!r} N)")
    if duration_s is not None:
        patch["simulation"] = {"duration_s": float(duration_s)}
    if velocity is not None:
        values = [float(v) for v in velocity]
        if len(values) not in (1, 2):
            raise ConfigError(f"--velocity={velocity!r} takes one or two numbers (m/s)")
        patch["walk_velocity_mps"] = check_walking_velocity("--velocity", (values + [0.0])[:2],
                                                            scenario.gait)
    if force_n is not None or candidate is not None:
        patch["reach"] = {}
        if force_n is not None:
            patch["reach"]["force_n"] = float(force_n)
        if candidate is not None:
            patch["reach"]["candidate"] = str(candidate)
    scenario = yaml_load_typed(schema=type(scenario), data=json.dumps(patch), defaults=scenario)
    return scenario.validate()


def footstep_errors(log) -> np.ndarray:
    """(K, 5) rows [touchdown_s, side (1 left), planned_x, planned_y, error_m] per touchdown.

    The planned footstep is the MPC's ``next_footstep`` just before its touchdown time;
    the actual one is that side's sole centre ``TOUCHDOWN_SETTLE_S`` later.
    """
    times = log.times_s
    plan = log.footstep
    rows = []
    if plan.size == 0 or not np.any(plan[:, 2]):
        return np.zeros((0, 5))
    touchdowns = sorted({float(t) for t in plan[:, 2] if t > 0.0})
    for touchdown in touchdowns:
        before = np.flatnonzero((plan[:, 2] == touchdown) & (times < touchdown))
        after = np.flatnonzero(times >= touchdown + TOUCHDOWN_SETTLE_S)
        if before.size == 0 or after.size == 0:
            continue
        k_plan, k_real = before[-1], after[0]
        side = int(plan[k_plan, 3] > 0.5)
        planned = plan[k_plan, 0:2]
        actual = log.sole_positions[k_real, 0 if side else 1, :2]
        rows.append([touchdown, side, planned[0], planned[1],
                     float(np.linalg.norm(actual - planned))])
    return np.array(rows).reshape(-1, 5)


def hand_force_metrics(log) -> dict:
    """Hand-force tracking once settled in contact (mode 2, >= CONTACT_SETTLE_S in).

    Returns RMS of |f_measured - f_desired| (N), the largest relative normal-force error,
    the largest tangential / normal ratio of the true force, and the samples judged.
    """
    mode = log.hand_mode
    times = log.times_s
    in_contact = mode == 2
    judged = np.zeros_like(in_contact)
    start = None
    for k in range(len(times)):
        if in_contact[k]:
            start = times[k] if start is None else start
            judged[k] = times[k] - start >= CONTACT_SETTLE_S
        else:
            start = None
    result = {"hand_force_rms_error_n": None, "hand_normal_force_error_max_ratio": None,
              "hand_tangential_over_normal_max": None, "hand_force_samples": int(judged.sum())}
    if not np.any(judged):
        return result
    error = log.hand_force_measured[judged] - log.hand_force_desired[judged]
    result["hand_force_rms_error_n"] = float(np.sqrt(np.mean(np.sum(error**2, axis=1))))
    n = log.hand_normal / max(np.linalg.norm(log.hand_normal), 1e-12)
    desired_n = log.hand_force_desired[judged] @ n
    measured_n = log.hand_force_measured[judged] @ n
    ok = desired_n > 1e-6
    if np.any(ok):
        result["hand_normal_force_error_max_ratio"] = float(
            np.max(np.abs(measured_n[ok] - desired_n[ok]) / desired_n[ok]))
    true = log.hand_force_true[judged]
    true_n = true @ n
    tangential = np.linalg.norm(true - np.outer(true_n, n), axis=1)
    result["hand_tangential_over_normal_max"] = float(
        np.max(tangential / np.maximum(true_n, 1e-9)))
    return result


def summarize(log, command: str | None = None) -> dict:
    """The summary.json fields of a SimulationLog (see the module docstring), computed up
    to the fall (``log.until_fall()``); the shared keys of
    :data:`drake_handmpc.running.run_folder.SHARED_SUMMARY_KEYS` included."""
    from drake_handmpc.running.run_folder import summary_fields

    log = log.until_fall()
    com_error = log.com[:, :3] - log.com_desired[:, :3]
    steps = footstep_errors(log)
    summary = {
        **summary_fields(command=command or log.task, fell=log.fell,
                         fall_time_s=log.fall_time_s, fall_reason=log.fall_reason,
                         sim_time_s=log.sim_time_s, wall_time_s=log.wall_time_s),
        "scenario": log.scenario_name,
        "task": log.task,
        "com_tracking_rms_m": float(np.sqrt(np.mean(np.sum(com_error**2, axis=1)))),
        "com_tracking_max_m": float(np.max(np.linalg.norm(com_error, axis=1))),
        "footstep_count": int(steps.shape[0]),
        "footstep_error_max_m": float(np.max(steps[:, 4])) if steps.size else None,
        "qp_failures": int(log.qp_failures),
        "qp_solves": int(log.qp_solves),
        "gravity_fallbacks": int(log.gravity_fallbacks),
        "mpc_failures": int(log.mpc_failures),
        "real_time_factor": float(log.real_time_factor),
        "error": log.error or None,
    }
    summary.update(hand_force_metrics(log))
    return summary


def write_outputs(log, summary: dict, out: Path, scenario=None) -> list[Path]:
    """Writes log.npz (the whole run, to the stop), summary.json, the resolved
    scenario.yaml (with ``scenario``) and the figures (up to the fall) into ``out``;
    returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drake_handmpc.running.run_folder import write_scenario_yaml, write_summary

    out.mkdir(parents=True, exist_ok=True)
    paths = [log.save_npz(out / "log.npz")]
    paths.append(write_summary(out, summary))
    if scenario is not None:
        paths.append(write_scenario_yaml(out, scenario))
    log = log.until_fall()

    t = log.times_s
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for axis, (label, index) in zip(axes, (("x", 0), ("y", 1), ("z", 2)), strict=True):
        axis.plot(t, log.com_desired[:, index], "--", label="desired (MPC / reference)")
        axis.plot(t, log.com[:, index], label="measured")
        axis.set_ylabel(f"CoM {label} [m]")
        axis.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    axes[0].set_title(f"{log.scenario_name}: CoM tracking, RMS error "
                      f"{summary['com_tracking_rms_m'] * 100:.2f} cm")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(out / "com_tracking.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    from drake_handmpc.experiments.footstep_figure import write_footsteps_figure

    steps = footstep_errors(log)
    error = summary.get("footstep_error_max_m")
    paths.append(write_footsteps_figure(
        log, out / "footsteps.png", scenario, planned=steps[:, 2:4] if steps.size else None,
        title=f", max footstep error {error * 100:.2f} cm" if error is not None else ""))

    if log.task == "reach":
        n = log.hand_normal / max(np.linalg.norm(log.hand_normal), 1e-12)
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        axes[0].plot(t, log.hand_force_desired @ n, "--", label="commanded")
        axes[0].plot(t, log.hand_force_measured @ n, label="measured (sensor)")
        axes[0].set_ylabel("normal force [N]")
        axes[0].legend(loc="best")
        tangential = log.hand_force_true - np.outer(log.hand_force_true @ n, n)
        axes[1].plot(t, np.linalg.norm(tangential, axis=1), label="|tangential|")
        axes[1].plot(t, np.maximum(log.hand_force_true @ n, 0.0), ":",
                     label="mu f_n (mu = 1 bound)")
        axes[1].set_ylabel("force [N]")
        axes[1].legend(loc="best")
        axes[2].plot(t, log.hand_mode)
        axes[2].set_ylabel("hand mode")
        axes[2].set_yticks([0, 1, 2, 3], ["idle", "reach", "contact", "release"])
        axes[-1].set_xlabel("time [s]")
        for axis in axes:
            axis.grid(True, alpha=0.3)
        axes[0].set_title("hand force, commanded vs measured")
        fig.tight_layout()
        paths.append(out / "hand_force.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    return paths


def print_summary(summary: dict, keys) -> None:
    """Prints ``keys`` of a run summary one per line (floats to 4 digits), then its error."""
    for key in keys:
        value = summary.get(key)
        if isinstance(value, float) and math.isfinite(value):
            value = f"{value:.4g}"
        print(f"  {key}: {value}")
    if summary.get("error"):
        print(f"  error: {summary['error']}")
    for warning in summary.get("warnings") or ():
        print(f"  warning: {warning}")


def compare_hand_force_modes(scenario, out: Path, progress: bool = False) -> dict:
    """Runs ``scenario`` once per hand-force mode; writes each into ``out/<mode>`` and
    ``out/hand_force_modes.png``; returns ``{mode: summary}``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pydrake.common.yaml import yaml_load_typed

    from drake_handmpc.running.simulation import simulate
    from drake_handmpc.whole_body.config import HAND_FORCE_MODES

    out.mkdir(parents=True, exist_ok=True)
    summaries, logs = {}, {}
    for mode in HAND_FORCE_MODES:
        patch = json.dumps({"whole_body": {"hand_force_mode": mode}})
        variant = yaml_load_typed(schema=type(scenario), data=patch, defaults=scenario).validate()
        logs[mode] = simulate(variant, progress=progress)
        summaries[mode] = summarize(logs[mode], "reach")
        write_outputs(logs[mode], summaries[mode], out / mode, variant)
        logs[mode] = logs[mode].until_fall()
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for mode, log in logs.items():
        n = log.hand_normal / max(np.linalg.norm(log.hand_normal), 1e-12)
        rms = summaries[mode]["hand_force_rms_error_n"]
        label = f"{mode} (RMS error {rms:.3g} N)" if rms is not None else mode
        line, = axes[0].plot(log.times_s, log.hand_force_measured @ n, label=label)
        axes[0].plot(log.times_s, log.hand_force_desired @ n, "--", color=line.get_color(),
                     lw=0.8)
        com_error = np.linalg.norm(log.com[:, :3] - log.com_desired[:, :3], axis=1)
        axes[1].plot(log.times_s, com_error * 1000.0, label=mode)
    axes[0].set_ylabel("normal hand force [N]\n(dashed: commanded)")
    axes[0].set_title("hand force: the paper's feedback law vs the force inside the ID QP")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].set_ylabel("CoM tracking error [mm]")
    axes[1].set_xlabel("time [s]")
    axes[1].legend(loc="best", fontsize=8)
    for axis in axes:
        axis.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "hand_force_modes.png", dpi=120)
    plt.close(fig)
    from drake_handmpc.running.run_folder import write_json

    write_json(out / "modes.json", summaries)
    return summaries


def run(args) -> int:
    from drake_handmpc.running import run_folder
    from drake_handmpc.running.simulation import simulate
    from drake_handmpc.scenarios.scenario import check_scenario_arguments

    run_folder.start_run(args)
    name = args.command_name
    check_scenario_arguments(args.scenario, args.scenario_name, args.overrides)
    scenario = make_scenario(
        name, scenario_file=args.scenario, scenario_name=args.scenario_name,
        overrides=args.overrides, duration_s=args.duration,
        velocity=getattr(args, "velocity", None), force_n=getattr(args, "force", None),
        candidate=getattr(args, "candidate", None),
    )
    if getattr(args, "compare_modes", False):
        summaries = compare_hand_force_modes(scenario, Path(args.out),
                                             progress=not args.no_progress)
        for mode, summary in summaries.items():
            print(f"{mode}: fell {summary['fell']}, hand_force_rms_error_n "
                  f"{summary['hand_force_rms_error_n']}, normal error max ratio "
                  f"{summary['hand_normal_force_error_max_ratio']}, com_tracking_rms_m "
                  f"{summary['com_tracking_rms_m']:.4g}")
        completed = not any(summary["error"] for summary in summaries.values())
        code = run_folder.exit_code_for(completed)
        run_folder.write_scenario_yaml(args.out, scenario)
        run_folder.write_run_json(args.out, args, seed=scenario.simulation.random_seed,
                                  exit_code=code)
        print(f"  wrote {args.out}/hand_force_modes.png, modes.json and one folder per mode")
        return code
    log = simulate(scenario, progress=not args.no_progress)
    summary = summarize(log, name)
    paths = write_outputs(log, summary, Path(args.out), scenario)
    # A fall is a result (exit 0); a simulation the simulator aborted did not complete.
    code = run_folder.exit_code_for(not summary["error"])
    paths.append(run_folder.write_run_json(args.out, args, seed=scenario.simulation.random_seed,
                                           exit_code=code))
    print(f"{name}: scenario {scenario.name!r}, {summary['sim_time_s']:.2f} s simulated "
          f"in {summary['wall_time_s']:.1f} s (real-time factor "
          f"{summary['real_time_factor']:.2f})")
    print_summary(summary, ("fell", "com_tracking_rms_m", "footstep_error_max_m",
                            "hand_force_rms_error_n", "hand_normal_force_error_max_ratio",
                            "hand_tangential_over_normal_max", "qp_failures", "mpc_failures"))
    print(f"  wrote {len(paths)} files into {args.out}")
    return code
