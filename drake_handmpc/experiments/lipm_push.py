"""Push toward a wall on the reduced model, with and without the hand (Algorithm 1).

``drake-handmpc lipm-push`` runs a reduced scenario (``plant: lipm``, ``task: demo``;
the shipped ``lipm_push`` unless ``--scenario`` names another): the Stage-1 MPC on the
LIPM plant next to a wall on the robot's left (+y), with footsteps kept the wall's
``foot_clearance_m`` from its face (a no-step half-plane), contact candidates on the wall, the
``HandContactPlannerSystem`` choosing one by the MIQP when the slack turns
non-zero, and the ``ReducedHand`` (kinematic hand + friction-limited wall)
applying the planned force. The push acts toward the wall. ``--no-hand`` runs
the same push with the planner disabled.

Writes into ``--out DIR``: ``log.npz`` (the run's log, by the field names of
``SimulationLog``), ``lipm_push.png`` (the paper's Fig. 2: ZMP with the shifted support
polygon; hand force; mode over time), ``summary.json`` (the closed loop's summary,
``drake_handmpc.running.closed_loop``, one meaning per key on both plants: ``fell``,
``fall_time_s``, ``fall_reason``, ``chosen_contact``, ``mode_sequence``,
``max_hand_force_n`` (the applied hand force's largest norm while the planner is
IN_CONTACT, N; null without contact), ``max_hand_normal_force_n`` (its largest component
along the chosen candidate's normal, N), ``slip_ticks``, ``stage1_terminal``, ``trigger``,
``slack_bound_m``, ``max_slack_before_contact_m``, ..., and ``wall_y_m``) and
``run.json``.

A fall is the :class:`~drake_handmpc.stations.lipm_plant.LipmPlant` criterion:
the capture point more than 0.5 m outside the region of LIPM ZMPs the feet
and the applied hand force can give (so leaning on the wall through the hand
is not a fall), or the CoM closer than the wall's ``body_clearance_m`` (0.25 m)
to the wall face (the trunk touches it). The run stops ``falls.FALL_STOP_MARGIN_S``
after the fall and the summary and figure end at the fall time.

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
from pathlib import Path

from drake_handmpc.contact_planner import METHODS
from drake_handmpc.core.config import PushConfig, RobotConfig
from drake_handmpc.core.validation import require_finite_scalar
from drake_handmpc.running.closed_loop import run_closed_loop
from drake_handmpc.running.reduced_loop import (
    DEFAULT_PUSH_DURATION_S,
    DEFAULT_PUSH_FORCE_N,
    DEFAULT_PUSH_START_S,
)
from drake_handmpc.running.run_log import PLAN_FIELDS, index_signal_for_file


def plot_lipm_push(log, robot: RobotConfig, scale: float, path: Path, title: str) -> None:
    """The paper's Fig. 2 on the y axis: ZMP with the shifted support polygon; force; mode
    (``log`` a reduced run's SimulationLog)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drake_handmpc.experiments.lipm_walk import support_bounds

    t = log.times_s
    feet = log.foot_state
    fig, axes = plt.subplots(3, 1, figsize=(10, 10), sharex=True)
    ax = axes[0]
    lo, hi, lo_c, hi_c = support_bounds(feet, 1, 0.5 * robot.foot_width_m, scale)
    shift = log.hand_zmp_shift[:, 1]
    ax.fill_between(t, lo, hi, color="0.85", label="support polygon (real)")
    ax.fill_between(t, lo_c, hi_c, color="tab:green", alpha=0.35, label="conservative polygon")
    ax.fill_between(t, lo_c - shift, hi_c - shift, color="tab:orange", alpha=0.35,
                    label="shifted by the hand (eq. 6)")
    ax.plot(t, log.com[:, 1], "tab:blue", label="CoM y")
    ax.plot(t, log.zmp[:, 1], "tab:red", lw=0.8, label="ZMP of the feet")
    ax.plot(t, log.zmp[:, 1] - shift, "k--", lw=0.8, label="Z_lipm = ZMP - Delta Z")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    ax = axes[1]
    for i, name in enumerate("xyz"):
        ax.plot(t, log.hand_force_desired[:, i], lw=0.8, ls="--", label=f"desired f_{name}")
        ax.plot(t, log.hand_force_true[:, i], lw=1.2, label=f"applied f_{name}")
    ax2 = ax.twinx()
    ax2.plot(t, log.push_force[:, 1], "k:", lw=0.8)
    ax2.set_ylabel("push y (N)")
    ax.set_ylabel("hand force on robot (N)")
    ax.legend(loc="upper left", fontsize=8, ncol=3)
    ax = axes[2]
    ax.step(t, log.hand_mode, where="post", label="mode")
    ax.step(t, log.reach_delay_steps[:, 0] / 10.0, where="post", label="N_D / 10")
    ax.set_yticks([0, 1, 2, 3], ["IDLE", "REACHING", "IN_CONTACT", "RELEASING"])
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


FLAG_FIELDS = {
    "--duration": "simulation.duration_s", "--push-force": "push.force_n",
    "--push-start": "push.start_s", "--push-duration": "push.duration_s",
    "--no-hand": "hand_enabled", "--hand-speed": "contact_planner.hand_speed",
    "--formulation": "contact_planner.formulation", "--method": "contact_planner.method",
    "--trigger": "contact_planner.trigger", "--replanning": "contact_planner.replanning",
    "--no-terminal-constraint": "mpc.terminal",
}
"""The scenario field each flag sets (a flag and ``--set`` for one field are refused);
``--wall-y`` and ``--mu`` move the scenario's one wall and set its candidates' friction."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from drake_handmpc.core.validation import (
        finite_float_arg,
        nonnegative_float_arg,
        positive_float_arg,
    )
    from drake_handmpc.scenarios.scenario import add_scenario_arguments

    add_scenario_arguments(parser, "a reduced scenario YAML file (plant: lipm, task: demo; "
                           "default: the shipped 'lipm_push')", "{mpc: {kind: support_hold}}",
                           FLAG_FIELDS)
    parser.add_argument("--duration", type=positive_float_arg, default=None,
                        help="simulated time, s (default: the scenario's, 6)")
    parser.add_argument("--push-force", type=nonnegative_float_arg, default=None,
                        help=f"push toward the wall, N (default: the scenario's, "
                             f"{DEFAULT_PUSH_FORCE_N:g})")
    parser.add_argument("--push-start", type=nonnegative_float_arg, default=None,
                        help=f"push onset, s (default: the scenario's, {DEFAULT_PUSH_START_S:g}); "
                             "the push must end within --duration")
    parser.add_argument("--push-duration", type=nonnegative_float_arg, default=None,
                        help=f"push length, s (default: the scenario's, "
                             f"{DEFAULT_PUSH_DURATION_S:g})")
    parser.add_argument("--wall-y", type=finite_float_arg, default=None,
                        help="move the scenario's wall so that its face is WALL_Y m from the "
                             "start (the shipped one: 0.75, on the left)")
    parser.add_argument("--mu", type=positive_float_arg, default=None,
                        help="friction of every candidate of the wall (default: the scenario's)")
    parser.add_argument("--formulation", choices=("qp1", "qp2"), default=None,
                        help="the MIQP's force formulation (default: the scenario's, qp1)")
    parser.add_argument("--method", choices=METHODS,
                        default=None,
                        help="MIQP back end (default: the scenario's, branch_and_bound)")
    parser.add_argument("--hand-speed", type=positive_float_arg, default=None,
                        help="hand speed of the reach model, m/s (default: the scenario's)")
    parser.add_argument("--no-terminal-constraint", action="store_true",
                        help="Stage-1 MPC without the terminal capture constraint "
                             "(mpc.terminal none: the paper's Stage 1)")
    parser.add_argument("--trigger", choices=("slack", "dcm"), default=None,
                        help="what calls the hand (contact_planner.trigger; default slack)")
    parser.add_argument("--replanning", choices=("switch", "commit"), default=None,
                        help="hold the first choice (commit, the default), or re-solve the "
                             "MIQP while reaching and switch by the configured rule "
                             "(Algorithm 1)")
    parser.add_argument("--no-hand", action="store_true",
                        help="disable the hand planner (the hand options above are then "
                             "refused: they would have no effect)")
    parser.add_argument("--out", type=Path, default=Path("out/lipm_push"))
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


SUMMARY_PRINTED_KEYS = (
    "fell", "fall_time_s", "fall_reason", "chosen_contact", "contact_time_s",
    "mode_sequence", "max_hand_force_n", "max_hand_normal_force_n", "max_slack_before_contact_m",
    "slip_ticks", "mpc_failures")
"""The summary keys ``lipm-push`` prints (like ``demo``: the verdict, the contact, the
force); ``summary.json`` holds them all."""
HAND_ONLY_FLAGS = ("--hand-speed", "--formulation", "--method", "--trigger", "--replanning")
"""Flags that configure the hand planner, refused with ``--no-hand``."""
MAX_WALL_Y_M = 100.0
"""The farthest ``--wall-y`` accepted, in meters."""

def _log_column_names() -> dict:
    """The column names of ``lipm-push``'s arrays in ``log.npz`` (``column_names_<array>``;
    the CoM, ZMP, feet and push as lipm-walk names them)."""
    from drake_handmpc.experiments.lipm_walk import LOG_COLUMN_NAMES as WALK

    return {
        "column_names_com": WALK["column_names_com_state"],
        **{key: WALK[key] for key in ("column_names_zmp", "column_names_com_desired",
                                      "column_names_foot_state", "column_names_push_force")},
        "column_names_hand_force_true": ("fx_n", "fy_n", "fz_n"),
        "column_names_hand_force_desired": ("fx_n", "fy_n", "fz_n"),
        "column_names_palm_position": ("x_m", "y_m", "z_m"),
        "column_names_hand_zmp_shift": ("dx_m", "dy_m"),
    }


def log_arrays(log) -> dict:
    """The arrays of a reduced run's SimulationLog that ``log.npz`` holds, by field name
    (the signals every ``simulation.log_period_s``, the ``plan_*`` arrays per MPC tick;
    ``chosen_contact`` with NaN for no candidate)."""
    import dataclasses

    import numpy as np

    arrays = {item.name: getattr(log, item.name) for item in dataclasses.fields(log)
              if isinstance(getattr(log, item.name), np.ndarray)
              and (len(getattr(log, item.name)) == len(log.times_s)
                   or item.name in PLAN_FIELDS)}
    if "chosen_contact" in arrays:
        arrays["chosen_contact"] = index_signal_for_file(arrays["chosen_contact"])
    return arrays


def _flag(args, flag: str):
    return getattr(args, flag.removeprefix("--").replace("-", "_"))


def base_scenario(args):
    """The scenario ``--scenario`` / ``--scenario-name`` / ``--set`` give (default the
    shipped ``lipm_push``), before the other flags; refuses one that is not a reduced
    push (plant lipm, task demo)."""
    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.scenarios.scenario import (
        check_flags_against_set,
        check_scenario_arguments,
        load_scenario,
    )

    check_scenario_arguments(args.scenario, args.scenario_name, args.overrides)
    check_flags_against_set(args.overrides, {
        flag: (path, _flag(args, flag)) for flag, path in FLAG_FIELDS.items()})
    if args.scenario is None:
        scenario = load_scenario(None, args.scenario_name or "lipm_push", args.overrides)
    else:
        scenario = load_scenario(args.scenario, args.scenario_name, args.overrides)
    if scenario.plant != "lipm" or scenario.task != "demo":
        raise ConfigError(f"scenario {scenario.name!r} has plant={scenario.plant!r}, "
                          f"task={scenario.task!r}; lipm-push runs plant 'lipm', task 'demo' "
                          "(the humanoid's push is the demo command)")
    return scenario


def _push_from_args(args, scenario) -> PushConfig:
    """The scenario's push with the push flags that were given (not validated)."""
    push = scenario.push
    return PushConfig(
        force_n=push.force_n if args.push_force is None else args.push_force,
        start_s=push.start_s if args.push_start is None else args.push_start,
        duration_s=push.duration_s if args.push_duration is None else args.push_duration,
        direction=list(push.direction))


def check_arguments(args, scenario) -> None:
    """Refuses flag values no run of ``scenario`` could honour, naming the flag."""
    from drake_handmpc.core.config import MAX_PUSH_FORCE_N
    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.core.validation import check_push_window

    push = _push_from_args(args, scenario)
    duration = scenario.simulation.duration_s if args.duration is None else args.duration
    check_push_window(push.force_n, push.start_s, push.duration_s, duration)
    if args.push_force is not None and args.push_force > MAX_PUSH_FORCE_N:
        raise ConfigError(f"--push-force {args.push_force!r} must be <= {MAX_PUSH_FORCE_N:g} N")
    if args.no_hand:
        for flag in HAND_ONLY_FLAGS:
            value = _flag(args, flag)
            if value is not None:
                raise ConfigError(f"{flag} {value!r} has no effect with --no-hand")
    if args.no_terminal_constraint and not hasattr(scenario.mpc, "terminal"):
        raise ConfigError(f"--no-terminal-constraint has no effect on Stage-1 kind "
                          f"{type(scenario.mpc).kind!r} (it has no terminal condition)")
    if args.wall_y is not None:
        from drake_handmpc.environment.surface import FOOT_CLEARANCE_M

        if args.wall_y > MAX_WALL_Y_M:
            raise ConfigError(f"--wall-y {args.wall_y!r} m must be <= {MAX_WALL_Y_M:g} m")
        if args.wall_y <= FOOT_CLEARANCE_M:
            raise ConfigError(f"--wall-y {args.wall_y!r} m must be > the foot clearance "
                              f"{FOOT_CLEARANCE_M} m: the robot starts at y = 0, facing the "
                              "wall at +y")


def scenario_from_args(args, scenario=None):
    """The run's scenario: :func:`base_scenario` with the flags applied (``--wall-y``
    moves its one wall's face to that distance, ``--mu`` sets that wall's candidates'
    friction, the others set the fields of ``FLAG_FIELDS``); validated."""
    import dataclasses

    from drake_handmpc.environment import only_surface, place_wall

    scenario = base_scenario(args) if scenario is None else scenario
    check_arguments(args, scenario)
    scenario.push = _push_from_args(args, scenario)
    if args.duration is not None:
        scenario.simulation = dataclasses.replace(scenario.simulation, duration_s=args.duration)
    if args.no_hand:
        scenario.hand_enabled = False
    if args.wall_y is not None or args.mu is not None:
        wall = only_surface(scenario.surfaces, "wall")
        if args.wall_y is not None:
            place_wall(wall, require_finite_scalar("wall_y", args.wall_y))
        for candidate in wall.candidates if args.mu is not None else ():
            candidate.mu = float(args.mu)
    if args.no_terminal_constraint:
        scenario.mpc = dataclasses.replace(scenario.mpc, terminal="none")
    planner = {name: value for name, value in (
        ("hand_speed", args.hand_speed), ("formulation", args.formulation),
        ("method", args.method), ("trigger", args.trigger), ("replanning", args.replanning))
        if value is not None}
    scenario.contact_planner = dataclasses.replace(scenario.contact_planner, **planner)
    return scenario.validate()


def run(args) -> int:
    from drake_handmpc.experiments.humanoid_runs import print_summary
    from drake_handmpc.running import run_folder

    scenario = scenario_from_args(args)
    run_folder.start_run(args)
    push, mpc = scenario.push, scenario.mpc
    result = run_closed_loop(scenario, progress=not args.no_progress)
    log = result["log"]
    # The wall's face: its distance from the start, m (null without exactly one wall).
    walls = [s for s in scenario.surfaces if type(s).kind == "wall"]
    result["summary"] = {"command": "lipm-push", **result["summary"], "wall_y_m": (
        float(-walls[0].face_W()[1][:2] @ walls[0].face_W()[0][:2]) if len(walls) == 1
        else None)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    arrays = log_arrays(log)
    names = {key: value for key, value in _log_column_names().items()
             if key.removeprefix("column_names_") in arrays}
    run_folder.save_log_npz(out / "log.npz", arrays, names=names)
    title = f"push {push.force_n:g} N x {push.duration_s:g} s toward the wall, " + (
        "hand disabled" if args.no_hand else "hand enabled")
    plot_lipm_push(log.until_fall(), scenario.robot, mpc.support_polygon_scale,
                   out / "lipm_push.png", title)
    run_folder.write_summary(out, result["summary"])
    # The reduced closed loop draws no random numbers: no seed. A fall is a result: exit 0.
    run_folder.write_run_json(out, args, seed=None, exit_code=run_folder.EXIT_OK)
    summary = result["summary"]
    print(f"lipm-push: hand {'off' if args.no_hand else 'on'}, push {push.force_n:g} N x "
          f"{push.duration_s:g} s at {push.start_s:g} s, {scenario.name}; "
          f"{summary['sim_time_s']:.2f} s simulated in {summary['wall_time_s']:.1f} s")
    print_summary(summary, SUMMARY_PRINTED_KEYS)
    print(f"  wrote {out}/log.npz, lipm_push.png, summary.json, run.json "
          "(summary.json has every key)")
    return run_folder.EXIT_OK
