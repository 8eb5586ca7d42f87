"""The ``drake-handmpc`` command: one subcommand per job.

Each subcommand lives in its own module that defines ``add_arguments(parser)``
and ``run(args) -> int``; modules are imported only when their subcommand runs,
so ``drake-handmpc --help`` stays fast.

Errors: every invalid input (a flag, a YAML file, a ``--set`` override, an output
folder) is reported as one line on stderr, ``drake-handmpc COMMAND: error: MESSAGE``,
with exit status 2 and nothing simulated or written. ``--debug`` (before the command)
also prints the traceback. A run that completed exits 0, whatever the robot did (a fall
is a result, recorded in ``summary.json``); a run that could not complete (the simulator
aborted it, sweep cases failed) exits 1.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from drake_handmpc import __version__
from drake_handmpc.errors import HandMpcError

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
    "bench-lipm": ("bench_lipm", "lipm-push wall time against simulated time"),
}
"""Subcommand -> (module under drake_handmpc.experiments, one-line help)."""


class _Parser(argparse.ArgumentParser):
    """argparse with the package's one-line error format (exit status 2)."""

    def error(self, message: str):
        print(f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)",
              file=sys.stderr)
        sys.exit(2)


def one_line(text) -> str:
    """``text`` with its lines joined, so an error is always one line."""
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser; only ``command``'s module is imported for its arguments."""
    parser = _Parser(prog="drake-handmpc", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="on an error, print the traceback too")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND",
                                       parser_class=_Parser)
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
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_request:  # --help, or a usage error already printed
        return exit_request.code if isinstance(exit_request.code, int) else 2
    if args.command is None:
        parser.print_help()
        return 2
    try:
        module = importlib.import_module(_EXPERIMENTS + COMMANDS[args.command][0])
        check_common_arguments(args)
        from drake_handmpc import run_folder

        args.argv = argv  # for run.json: the command line as given
        run_folder.start_run(args)
        code = int(module.run(args) or 0)
        run_folder.record_run(args, code)
        return code
    except (HandMpcError, OSError) as error:
        return report_error(args, error)


def report_error(args: argparse.Namespace, error: BaseException) -> int:
    """Prints ``error`` as the one stderr line of a refused run (with ``--debug``, after
    its traceback); returns the exit status 2."""
    if getattr(args, "debug", False):
        traceback.print_exception(error)
    command = getattr(args, "command", None) or "command"
    print(f"drake-handmpc {command}: error: {describe_error(error)}", file=sys.stderr)
    return 2


def check_common_arguments(args: argparse.Namespace) -> None:
    """Checks the flags every command shares before its ``run`` touches anything:
    ``--out`` must be a folder this process can create or write into."""
    from drake_handmpc.validation import require_output_dir

    if getattr(args, "out", None) is not None:
        require_output_dir("--out", args.out)


def describe_error(error: BaseException) -> str:
    """One line for a package error or an OSError (which names its file)."""
    if isinstance(error, OSError) and not isinstance(error, HandMpcError):
        where = f"{error.filename}: " if error.filename else ""
        return one_line(f"{where}{error.strerror or error}")
    return one_line(error)


if __name__ == "__main__":
    sys.exit(main())
