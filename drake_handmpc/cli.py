"""The ``drake-handmpc`` command: one subcommand per job.

Each subcommand lives in its own module that defines ``add_arguments(parser)``
and ``run(args) -> int``; modules are imported only when their subcommand runs,
so ``drake-handmpc --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from drake_handmpc import __version__

_EXPERIMENTS = "drake_handmpc.experiments."
EXIT_CODE_EPILOG = (
    "exit status: 0 when the run completed, whatever the robot did (a fall is a result, "
    "recorded in summary.json); 2 for bad input; 1 when the run could not complete.")
"""The exit-code rule (``drake_handmpc.run_folder.EXIT_CODE_EPILOG``; repeated here so that
``--help`` imports nothing)."""

COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "the main job: push, reach the wall, recover"),
    "lipm-walk": ("lipm_walk", "Stage-1 MPC walking the reduced LIPM plant"),
    "bench-mpc": ("bench_mpc", "Stage-1 MPC solve times, two solvers"),
    "bench-miqp": ("bench_miqp", "contact MIQP back ends (paper Table I)"),
    "qp-compare": ("qp_compare", "QP1 vs QP2 sweep (paper Sec. V-B)"),
    "lipm-push": ("lipm_push", "push toward a wall on the reduced model"),
    "stand": ("humanoid_runs", "humanoid stands under the ID controller"),
    "walk": ("humanoid_runs", "humanoid walks, driven by the Stage-1 MPC"),
    "reach": ("humanoid_runs", "humanoid reaches a wall point, holds a force"),
    "bench-wbc": ("bench_wbc", "whole-body controller tick and real-time factor"),
    "push-sweep": ("push_sweep", "max recoverable impulse (paper Fig. 4)"),
    "push-map": ("push_map", "push direction x gait phase robustness map"),
    "bench-sweep": ("bench_sweep", "sweep executors, cases per second"),
}
"""Subcommand -> (module under drake_handmpc.experiments, one-line help)."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser; only ``command``'s module is imported for its arguments."""
    parser = argparse.ArgumentParser(prog="drake-handmpc", description=__doc__)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in COMMANDS.items():
        subparser = subparsers.add_parser(name, help=help_text, description=help_text,
                                          epilog=EXIT_CODE_EPILOG)
        if name == command:
            module = importlib.import_module(_EXPERIMENTS + module_name)
            if _takes_name(module):
                module.add_arguments(subparser, name)
            else:
                module.add_arguments(subparser)
    return parser


def _takes_name(module) -> bool:
    """Modules serving several subcommands accept the subcommand name too."""
    import inspect

    return len(inspect.signature(module.add_arguments).parameters) == 2


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    module = importlib.import_module(_EXPERIMENTS + COMMANDS[args.command][0])
    from drake_handmpc import run_folder

    args.argv = argv  # for run.json: the command line as given
    run_folder.start_run(args)
    code = int(module.run(args) or 0)
    run_folder.record_run(args, code)
    return code


if __name__ == "__main__":
    sys.exit(main())
