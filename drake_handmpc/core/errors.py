"""The package's one exception hierarchy, and the one line a refused run prints.

:func:`report_error` prints that line for the command line and for
``sweeps.runner.run_sweep_cli``.
"""

import sys
import traceback


class HandMpcError(Exception):
    """Base class of every error drake_handmpc raises on purpose."""


class ConfigError(HandMpcError, ValueError):
    """A configuration value or input argument is invalid.

    The message names the offending field and quotes its value, e.g.
    ``ConfigError("mpc.horizon_steps=0 must be a positive integer")``.
    """


def one_line(text) -> str:
    """``text`` with its lines joined, so an error is always one line."""
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def describe_error(error: BaseException) -> str:
    """One line for a package error or an OSError (which names its file)."""
    if isinstance(error, OSError) and not isinstance(error, HandMpcError):
        where = f"{error.filename}: " if error.filename else ""
        return one_line(f"{where}{error.strerror or error}")
    return one_line(error)


def report_error(args, error: BaseException) -> int:
    """Prints ``error`` as the one stderr line of a refused run,
    ``drake-handmpc COMMAND: error: MESSAGE`` (with ``args.debug``, after its traceback);
    returns the exit status 2."""
    if getattr(args, "debug", False):
        traceback.print_exception(error)
    command = getattr(args, "command", None) or "command"
    print(f"drake-handmpc {command}: error: {describe_error(error)}", file=sys.stderr)
    return 2
