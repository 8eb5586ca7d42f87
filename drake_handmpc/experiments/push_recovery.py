"""The command-line pieces ``push-sweep`` and ``push-map`` share: their flags, the grid
those flags describe, and running it through the sweep runner.

The push case, its bisection and the result tables are package code in
:mod:`drake_handmpc.sweeps.push` and :mod:`drake_handmpc.sweeps.push_tables`.
"""
from __future__ import annotations

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.sweeps.push import (
    WORKER,
    PushRecoveryCase,
    make_push_case,
    settings_fingerprint,
)
from drake_handmpc.sweeps.push_protocol import (
    MONOTONIC_GRID_POINTS,
    PLANTS,
    REAL_POLYGON_SCALE,
    RECOVERY_STEP_LABELS,
    STAGE1_POLYGONS,
)

# --------------------------------------------------------------------------- CLI pieces


def add_push_arguments(parser, *, default_plant: str, default_distances, default_phases,
                       default_out: str, default_baselines: str = "both") -> None:
    """The flags push-sweep and push-map share (plant, grid, bisection, output)."""
    from pathlib import Path

    from drake_handmpc.core.validation import (
        nonnegative_int_arg,
        positive_float_arg,
        seed_arg,
        unit_interval_arg,
    )

    def recovery_steps_arg(text: str) -> int:
        import argparse

        if text not in {str(k) for k in RECOVERY_STEP_LABELS}:
            raise argparse.ArgumentTypeError(
                f"{text!r} must be one of {', '.join(str(k) for k in RECOVERY_STEP_LABELS)}")
        return int(text)

    parser.add_argument("--plant", choices=PLANTS, default=default_plant,
                        help=f"closed loop to push (default {default_plant})")
    parser.add_argument("--distances", type=recovery_steps_arg, nargs="+",
                        default=list(default_distances),
                        metavar="K", help="wall distances by the recovery steps they allow "
                                          "before hand contact (0, 1, 2)")
    parser.add_argument("--phases", type=unit_interval_arg, nargs="+", default=list(default_phases),
                        metavar="PHASE", help="push onsets as fractions of the 2.2 s stride "
                                              "from the first lift-off of the wall-side foot, "
                                              "in [0, 1)")
    parser.add_argument("--push-duration", type=positive_float_arg, default=0.1,
                        help="fixed push duration, s (default 0.1)")
    parser.add_argument("--force-max", type=positive_float_arg, default=800.0,
                        help="bisection ceiling on the push force, N (default 800)")
    parser.add_argument("--force-tol", type=positive_float_arg, default=5.0,
                        help="bisection tolerance on the push force, N (default 5)")
    parser.add_argument("--settle", type=positive_float_arg, default=None,
                        help="simulated time after the push within which a fall counts, s "
                             "(default: until 1.0 s after the wall-side foot's second "
                             "touchdown after the push)")
    parser.add_argument("--grid-points", type=nonnegative_int_arg,
                        default=MONOTONIC_GRID_POINTS,
                        help="pushes of a coarse grid below each bisection's bracket, run to "
                             f"check monotonic survival (default {MONOTONIC_GRID_POINTS}; 0: "
                             "no check)")
    parser.add_argument("--baselines", choices=("both", "strongest", "none"),
                        default=default_baselines,
                        help="stepping-only (no-hand) cases per cell: the strongest (Stage 1 "
                             "on the real foot) and the paper-like (the conservative "
                             "polygon), only the strongest, or none (the hand alone: with the "
                             "hand disabled the contact_planner fields change nothing, so "
                             f"another --stage1 mode's baselines serve; default "
                             f"{default_baselines})")
    parser.add_argument("--hand-polygon", choices=STAGE1_POLYGONS, default="conservative",
                        help="the polygon the hand's runs plan Stage 1 on: 'conservative' "
                             "(the foot scaled by mpc.support_polygon_scale, 0.1: the "
                             "paper's, which calls the hand early) or 'real' (the real foot "
                             f"scaled by {REAL_POLYGON_SCALE}, as the strongest baseline: the "
                             "hand only adds to the same stepping; default conservative)")
    parser.add_argument("--mu", type=positive_float_arg, default=1.0,
                        help="wall friction coefficient")
    parser.add_argument("--seed", type=seed_arg, default=0, help="random seed of every run")
    parser.add_argument("--stage1", default="{}", metavar="YAML",
                        help="mpc / contact_planner fields for every run, e.g. "
                             "'{mpc: {terminal: none}, contact_planner: {trigger: dcm}}'")
    parser.add_argument("--set", dest="overrides", default="{}", metavar="YAML",
                        help="whole_body and hand fields for every run, e.g. '{whole_body: "
                             "{feedback_force_in_dynamics: measured}}' (the reduced model "
                             "takes hand fields only, not hand.contact_phase)")
    parser.add_argument("--out", type=Path, default=Path(default_out),
                        help=f"output folder (default {default_out})")


def cases_from_args(args, directions_xy) -> list[PushRecoveryCase]:
    """The grid (distance x direction x phase x hand on/off) the shared flags describe.

    Raises:
        ConfigError: an invalid flag value (named).
    """
    if not args.distances:
        raise ConfigError("--distances must name at least one wall distance")
    if not args.phases:
        raise ConfigError("--phases must name at least one gait phase")
    from drake_handmpc.core.config import MAX_PUSH_FORCE_N

    if args.force_max > MAX_PUSH_FORCE_N:
        raise ConfigError(f"--force-max {args.force_max!r} must be <= {MAX_PUSH_FORCE_N:g} N "
                          "(MAX_PUSH_FORCE_N)")
    import yaml

    from drake_handmpc.core.yaml_check import compose_yaml

    compose_yaml(args.stage1, "--stage1")  # depth, expansion, duplicate keys, tags
    compose_yaml(getattr(args, "overrides", "{}"), "--set")
    stage1 = yaml.safe_load(args.stage1)
    mpc = stage1.get("mpc") if isinstance(stage1, dict) else None
    if isinstance(mpc, dict) and "support_polygon_scale" in mpc:
        raise ConfigError("--stage1: mpc.support_polygon_scale is set per case by the sweep "
                          "(the baselines, and --hand-polygon for the hand's runs)")
    if args.force_tol > args.force_max:
        raise ConfigError(f"--force-tol {args.force_tol!r} must be <= --force-max "
                          f"{args.force_max!r}: a bracket finer than the whole range")
    # Per cell: the strongest stepping-only baseline (no hand, the real foot), the
    # paper-like one (no hand, the conservative polygon), and the hand.
    baselines = getattr(args, "baselines", "both")
    variants = [] if baselines == "none" else [(False, "real")]
    if baselines == "both":
        variants.append((False, "conservative"))
    variants.append((True, getattr(args, "hand_polygon", "conservative")))
    cases = []
    for k in sorted(set(args.distances)):
        for direction in directions_xy:
            for phase in sorted(set(args.phases)):
                for hand, polygon in variants:
                    cases.append(make_push_case(
                        plant=args.plant, recovery_steps=k, gait_phase=phase,
                        push_direction_xy=direction, push_duration_s=args.push_duration,
                        hand_enabled=hand, seed=args.seed, settle_s=args.settle,
                        force_max_n=args.force_max, force_tol_n=args.force_tol, mu=args.mu,
                        stage1=args.stage1, stage1_polygon=polygon,
                        overrides=getattr(args, "overrides", "{}"),
                        monotonic_grid_points=getattr(args, "grid_points",
                                                      MONOTONIC_GRID_POINTS)))
    return cases


def run_push_cases_cli(args, make_cases, sweep_name: str, summarize, csv_name: str):
    """The part of ``push-sweep`` and ``push-map`` that is the same: refuse a bad grid
    before writing anything, run (or resume) the sweep, and write ``results.json`` (the
    summary) and the per-case CSV into ``args.out``.

    Args:
        args: the parsed command line (push and executor arguments).
        make_cases: ``f(args) -> list[PushRecoveryCase]``.
        sweep_name: the command's name, for the manifest and the printout.
        summarize: ``f(records, cases) -> dict``, the command's summary.
        csv_name: the file name of the per-case table.
    Returns:
        (summary, output folder, exit code): summary None unless the sweep completed.
    """
    from pathlib import Path

    from drake_handmpc.sweeps import push_tables
    from drake_handmpc.sweeps.runner import run_sweep_cli

    cases = make_cases(args)  # a ConfigError names the flag; the command line reports it
    print(f"{sweep_name}: {len(cases)} cases ({args.plant}), results in {args.out}")
    results, code = run_sweep_cli(cases, WORKER, args.out, args, sweep_name=sweep_name,
                                  sweep_fingerprint=settings_fingerprint(cases[0]))
    out = Path(args.out)
    if results is None:
        return None, out, code
    records = list(results.records)
    summary = summarize(records, cases)
    push_tables.write_json(out / "results.json", summary)
    push_tables.write_csv(out / csv_name, push_tables.case_rows(records))
    return summary, out, 0


def finish_push_cases_cli(summary: dict, out, written: str) -> int:
    """Reports failed cases on stderr and the ``written`` files; returns the exit code
    (1 when a case failed)."""
    import sys

    if summary["n_failed"]:
        print(f"{summary['n_failed']} case(s) failed; see results.json 'failed'", file=sys.stderr)
    print(f"wrote {out}/{written}")
    return 1 if summary["n_failed"] else 0


def show(value, fmt: str) -> str:
    """``value`` formatted, or "n/a" for None (a cell with no result)."""
    return "n/a" if value is None else format(value, fmt)
