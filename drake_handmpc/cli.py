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

from drake_handmpc import __version__
from drake_handmpc.core.errors import HandMpcError, one_line, report_error

_EXPERIMENTS = "drake_handmpc.experiments."
EXIT_CODE_EPILOG = (
    "exit status: 0 when the run completed, whatever the robot did (a fall is a result, "
    "recorded in summary.json); 2 for bad input; 1 when the run could not complete.")
"""The exit-code rule (``drake_handmpc.running.run_folder.EXIT_CODE_EPILOG``; repeated here so that
``--help`` imports nothing)."""
DESCRIPTION = """\
Walking MPC with planned hand contacts (Mason et al., ICRA 2018) on Drake: one command
per job; each writes its data, figures and summary.json into --out DIR.
'drake-handmpc COMMAND --help' lists a command's options.

Errors: every invalid input (a flag, a YAML file, a --set override, an output folder) is
reported as one line on stderr, 'drake-handmpc COMMAND: error: MESSAGE', with exit
status 2 and nothing simulated or written. --debug (before the command) also prints the
traceback. A run that completed exits 0, whatever the robot did (a fall is a result,
recorded in summary.json); a run that could not complete (the simulator aborted it,
sweep cases failed) exits 1."""
"""The top-level ``--help`` text (plain text: argparse prints it as written)."""

OVERWRITE_HELP = (
    "let --out replace a folder that holds another command's run or files no run of this "
    "command wrote (the files this run does not write again are deleted when it ends). "
    "Without it such a folder is refused; a folder of this command's own earlier run is "
    "replaced by the rerun (a sweep's is resumed) without it")
"""The ``--overwrite`` help (the rule: ``drake_handmpc.running.run_folder.check_out_folder``)."""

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
    """argparse with the package's one-line error format (exit status 2).

    ``subcommand_parsers`` (top level only): the parser of each subcommand, so that an
    unrecognized flag is reported by, and points to the help of, its subcommand."""

    subcommand_parsers: dict[str, argparse.ArgumentParser] = {}

    def error(self, message: str):
        print(f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)",
              file=sys.stderr)
        sys.exit(2)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser; only ``command``'s module is imported for its arguments."""
    parser = _Parser(prog="drake-handmpc", description=DESCRIPTION,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.subcommand_parsers = {}
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="on an error, print the traceback too")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND",
                                       parser_class=_Parser)
    for name, (module_name, help_text) in COMMANDS.items():
        subparser = subparsers.add_parser(name, help=help_text, description=help_text,
                                          epilog=EXIT_CODE_EPILOG)
        parser.subcommand_parsers[name] = subparser
        if name == command:
            module = importlib.import_module(_EXPERIMENTS + module_name)
            if _takes_name(module):
                module.add_arguments(subparser, name)
            else:
                module.add_arguments(subparser)
            subparser.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)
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
        args, extras = parser.parse_known_args(argv)
        if extras:  # the subcommand's error, pointing to its own --help
            parser.subcommand_parsers.get(args.command, parser).error(
                f"unrecognized arguments: {' '.join(extras)}")
    except SystemExit as exit_request:  # --help, or a usage error already printed
        return exit_request.code if isinstance(exit_request.code, int) else 2
    if args.command is None:
        parser.print_help()
        return 2
    try:
        module = importlib.import_module(_EXPERIMENTS + COMMANDS[args.command][0])
        if getattr(args, "out", None) is None and hasattr(module, "default_out"):
            args.out = module.default_out(args)
        check_common_arguments(args, argv)
        from drake_handmpc.running import run_folder

        args.argv = argv  # for run.json: the command line as given
        run_folder.start_run(args)
        code = int(module.run(args) or 0)
        if code != run_folder.EXIT_BAD_INPUT:
            run_folder.finish_out_folder(getattr(args, "out_folder", None))
        run_folder.record_run(args, code)
        if code != run_folder.EXIT_BAD_INPUT and getattr(args, "out", None) is not None:
            run_folder.refresh_files_list(args.out)
        return code
    except (HandMpcError, OSError) as error:
        return report_error(args, error)


def check_common_arguments(args: argparse.Namespace, argv=()) -> None:
    """Checks the flags every command shares before its ``run`` touches anything:
    ``--out`` must be given as a non-empty path (an empty one would mean the current
    folder), be a folder this process can create or write into, and hold nothing this
    command may not replace (:func:`drake_handmpc.running.run_folder.check_out_folder`)."""
    from drake_handmpc.core.errors import ConfigError
    from drake_handmpc.core.validation import require_output_dir
    from drake_handmpc.running.run_folder import check_out_folder

    argv = list(argv)
    for index, item in enumerate(argv):
        value = (argv[index + 1] if item == "--out" and index + 1 < len(argv)
                 else item[len("--out="):] if item.startswith("--out=") else None)
        if value is not None and not value.strip():
            raise ConfigError(f"--out {value!r} is empty; name a folder (an empty path would "
                              "write into the current folder)")
    if getattr(args, "out", None) is not None:
        require_output_dir("--out", args.out)
        args.out_folder = check_out_folder(args.out, args.command,
                                           overwrite=getattr(args, "overwrite", False))


if __name__ == "__main__":
    sys.exit(main())
