"""Run folders that describe themselves: the pieces every ``drake-handmpc`` command shares.

Each command writes into its ``--out`` folder:

- ``run.json`` (:func:`write_run_json`): the package and Drake versions, the command and
  its command line, the random seed (null for a command that draws no random numbers),
  the UTC start time, the wall time and the exit code;
- ``scenario.yaml`` (:func:`write_scenario_yaml`), the resolved scenario, for the
  commands that run one (loadable again with ``--scenario``);
- ``summary.json`` (:func:`write_summary`), whose shared keys (:data:`SHARED_SUMMARY_KEYS`)
  mean the same thing in every command: ``fell`` (bool, or null where no robot is
  simulated), ``fall_time_s`` (s, null for no fall), ``fall_reason`` (null for no fall),
  ``sim_time_s`` (where the simulation ended, s) and ``wall_time_s``. Absent values are
  ``null``, never a sentinel such as ``""``, 0 or -1; keys carry their SI unit (``_s``, ``_m``,
  ``_n``, ``_ns``, ``_mps``);
- ``log.npz`` with the names of what it holds (:func:`save_log_npz`).

``run.json`` also lists ``files``, every file the run left in the folder (relative paths),
so that a later command can tell a run's own files from any other.

Output folders never mix (:func:`check_out_folder`, before the command runs): ``--out``
must be new, empty, or hold an earlier run of the same command. A rerun of the same
command replaces that run: the files of the old run this one does not write again are
deleted when it ends (the sweeps, which resume, keep them: rerunning a sweep into its
folder resumes it). A folder holding another command's run, or files no run of this
command wrote, is refused unless ``--overwrite`` is given, which makes the run replace
it the same way (its files this run does not rewrite are deleted at the end; refused for
the current folder, one of its parents, and the home folder). An empty ``--out`` is
refused (it would mean the current folder).

The exit-code rule (:data:`EXIT_CODE_EPILOG`, in every command's ``--help``): a completed
run exits 0 whatever the robot did (a fall is a result, recorded in the summary); bad input
exits 2; a run that could not complete exits 1.

Progress bars count simulated seconds (:func:`sim_progress`, the rate reads in simulated
seconds per wall second) or sweep cases with an ETA (:func:`case_progress`).
"""

from __future__ import annotations

import datetime
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

EXIT_OK = 0
"""The run completed (whatever the robot did: a fall is a result)."""
EXIT_RUN_FAILED = 1
"""The run could not complete (a failed sweep case, a crash)."""
EXIT_BAD_INPUT = 2
"""Bad input: a flag, a file or a value the package refused before running."""

EXIT_CODE_EPILOG = (
    "exit status: 0 when the run completed, whatever the robot did (a fall is a result, "
    "recorded in summary.json); 2 for bad input; 1 when the run could not complete.")
"""The exit-code rule as every command's ``--help`` states it."""

SHARED_SUMMARY_KEYS = ("command", "fell", "fall_time_s", "fall_reason", "sim_time_s",
                       "wall_time_s")
"""Keys every ``summary.json`` has, with one meaning across commands (module docstring)."""

RUN_JSON_KEYS = ("package", "package_version", "drake_version", "command", "command_line",
                 "seed", "start_time_utc", "wall_time_s", "exit_code", "files")
"""Keys of ``run.json``."""


def exit_code_for(completed: bool) -> int:
    """The exit code of a run that got past its input checks: 0 if it completed, else 1."""
    return EXIT_OK if completed else EXIT_RUN_FAILED


# ----------------------------------------------------------------------------- run.json


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second with a ``Z`` suffix."""
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def versions() -> dict:
    """The package's and Drake's versions (``"unknown"`` where no metadata is installed)."""
    from importlib import metadata

    result = {}
    for key, distribution in (("package_version", "drake_handmpc"), ("drake_version", "drake")):
        try:
            result[key] = metadata.version(distribution)
        except metadata.PackageNotFoundError:
            result[key] = "unknown"
    return result


class RunClock:
    """The start of one run: its UTC time and a monotonic clock for its wall time."""

    def __init__(self):
        self.start_time_utc = utc_now()
        self._start = time.perf_counter()

    def wall_time_s(self) -> float:
        """Seconds since the start."""
        return time.perf_counter() - self._start


def start_run(args) -> RunClock:
    """The run's clock, kept on ``args`` (``args.run_clock``) for :func:`write_run_json`;
    an earlier one (the command line's) is kept."""
    clock = getattr(args, "run_clock", None)
    if clock is None:
        clock = RunClock()
        args.run_clock = clock
    return clock


def write_run_json(out, args, *, seed=None, exit_code: int = EXIT_OK,
                   extra: dict | None = None) -> Path:
    """Writes ``out/run.json`` (module docstring) for the run ``args`` describes.

    Args:
        out: the run's output folder (created if needed).
        args: the parsed command line (``args.command`` and, when the run came through
            :func:`drake_handmpc.cli.main`, ``args.argv`` and ``args.run_clock``).
        seed: the run's random seed (an int), or None when it draws no random numbers.
        exit_code: the exit code the run returns.
        extra: more keys to record.
    """
    clock = getattr(args, "run_clock", None) or RunClock()
    argv = getattr(args, "argv", None)
    if argv is None:
        argv = sys.argv[1:]
    document = {
        "package": "drake_handmpc",
        **versions(),
        "command": getattr(args, "command", None),
        "command_line": ["drake-handmpc", *[str(a) for a in argv]],
        "seed": None if seed is None else int(seed),
        "start_time_utc": clock.start_time_utc,
        "wall_time_s": float(clock.wall_time_s()),
        "exit_code": int(exit_code),
        "files": sorted({*folder_files(out), "run.json"}),
        **(extra or {}),
    }
    return write_json(Path(out) / "run.json", document)


def record_run(args, exit_code: int) -> Path | None:
    """Writes ``run.json`` into ``args.out`` for a command that did not write its own in
    this run (the sweeps and benchmarks: their seed is ``args.seed`` where they take one);
    returns its path, or None without an output folder or for bad input (which writes
    nothing)."""
    out = getattr(args, "out", None)
    if exit_code == EXIT_BAD_INPUT or out is None or not Path(out).is_dir():
        return None
    path = Path(out) / "run.json"
    clock = start_run(args)
    if path.is_file():
        try:
            if json.loads(path.read_text()).get("start_time_utc") == clock.start_time_utc:
                return path  # the command wrote it, with what it knows (the scenario seed)
        except (OSError, ValueError, AttributeError):
            pass
    _record_summary(out, args, clock)
    return write_run_json(out, args, seed=getattr(args, "seed", None), exit_code=exit_code)


def _record_summary(out, args, clock: RunClock) -> None:
    """``summary.json`` with the shared keys for a command that writes none of its own (the
    sweeps and benchmarks, whose results are in their own files): no single robot run, so
    ``fell``, ``fall_time_s`` and ``sim_time_s`` are null. A summary the command wrote in
    this run (newer than its start) is kept."""
    path = Path(out) / "summary.json"
    started = time.time() - clock.wall_time_s()
    if path.is_file() and path.stat().st_mtime >= started - 1.0:
        return
    write_summary(out, summary_fields(command=getattr(args, "command", None),
                                      fell=None, fall_time_s=None, fall_reason=None,
                                      sim_time_s=None, wall_time_s=clock.wall_time_s()))


# ----------------------------------------------------------------------------- --out folders

RESUMABLE_COMMANDS = frozenset({"push-sweep", "push-map", "qp-compare"})
"""Commands whose rerun into their own folder resumes it (the sweep runner's), so the
earlier run's files are kept."""


MAX_REPLACED_FILES = 10_000
"""The most files a run folder that a run replaces may hold (a larger folder is no run
folder: refused, rather than listed for minutes)."""


def _iter_files(folder: Path):
    """(relative POSIX path, path) of every file under ``folder``, lazily; symbolic links
    are listed, not followed."""
    for root, _, names in os.walk(folder):
        for name in names:
            path = Path(root) / name
            yield path.relative_to(folder).as_posix(), path


def folder_files(folder, limit: int | None = None) -> dict[str, tuple[int, int, int]]:
    """Every file under ``folder`` (relative POSIX path -> (inode, mtime in ns, size));
    empty for a missing folder. With ``limit``, a folder holding more files raises
    ConfigError naming it."""
    folder = Path(folder)
    if not folder.is_dir():
        return {}
    files = {}
    for name, path in _iter_files(folder):
        if limit is not None and len(files) >= limit:
            from drake_handmpc.core.errors import ConfigError

            raise ConfigError(f"--out {str(folder)!r} holds more than {limit} files: no run "
                              "folder; pick a folder of its own")
        status = path.lstat()
        files[name] = (status.st_ino, status.st_mtime_ns, status.st_size)
    return files


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None


def _run_owner(folder: Path, command: str) -> tuple[str | None, list | None]:
    """(the command whose run ``folder`` holds, the files its run.json lists) from its
    ``run.json``, or for a sweep interrupted before it wrote one from the sweep runner's
    ``manifest.json`` (in the folder or one level down, its ``sweep_name`` the command's
    name, or that name and a suffix); (None, None) when none names a command."""
    document = _read_json(folder / "run.json")
    if isinstance(document, dict) and document.get("package") == "drake_handmpc" and \
            isinstance(document.get("command"), str):
        files = document.get("files")
        return document["command"], (files if isinstance(files, list) else None)
    for manifest in [folder / "manifest.json", *sorted(folder.glob("*/manifest.json"))]:
        document = _read_json(manifest)
        if isinstance(document, dict) and isinstance(document.get("sweep_name"), str):
            name = document["sweep_name"]
            # A sweep's manifest names its command, or the command and a suffix.
            mine = name == command or name.startswith(command + "-")
            return (command if mine else name), None
    return None, None


def check_out_folder(out, command: str, *, overwrite: bool = False) -> dict:
    """Refuses an ``--out`` folder this command may not write into (module docstring);
    returns what :func:`finish_out_folder` needs at the end of the run. Writes nothing.

    Raises ConfigError naming ``--out`` and what the folder holds.
    """
    from drake_handmpc.core.errors import ConfigError

    folder = Path(out)
    state = {"out": str(folder), "stale_candidates": {}}
    first = next(_iter_files(folder), None) if folder.is_dir() else None
    if first is None:
        return state  # new, or empty (empty subfolders only)
    owner, listed = _run_owner(folder, command)
    if overwrite and owner != command:
        _refuse_overwriting_a_working_folder(folder)
    if owner == command or overwrite:
        files = folder_files(folder, limit=MAX_REPLACED_FILES)
        foreign = sorted(set(files) - set(listed or files) - {"run.json"}) \
            if owner == command else sorted(files)
    else:  # refused below: no need to list every file of a foreign folder
        files, foreign = {}, [first[0]]
    if owner != command or foreign:
        if owner is not None and owner != command:
            what = f"holds a run of {owner!r}"
        elif owner == command:
            what = (f"holds a {command} run and {len(foreign)} files it did not write "
                    f"(e.g. {foreign[0]!r})")
        else:
            what = f"holds files no drake-handmpc run wrote (e.g. {foreign[0]!r})"
        if not overwrite:
            raise ConfigError(
                f"--out {str(out)!r} {what}; {command} writes into a new or empty folder or "
                "one of its own runs: pick another --out, or add --overwrite to replace it")
        _refuse_overwriting_a_working_folder(folder)
    elif command in RESUMABLE_COMMANDS:
        return state  # its own sweep: resumed, every file kept
    state["stale_candidates"] = files
    return state


def _refuse_overwriting_a_working_folder(folder: Path) -> None:
    from drake_handmpc.core.errors import ConfigError

    resolved = folder.resolve()
    cwd = Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents or resolved == Path.home().resolve():
        raise ConfigError(f"--out {str(folder)!r} --overwrite would delete files of the "
                          "current folder, one of its parents or the home folder; pick a "
                          "folder of its own")


def finish_out_folder(state: dict | None) -> list[str]:
    """At the end of a run: deletes the files that were in ``--out`` before it (as
    :func:`check_out_folder` found them) and that it did not write again, then the folders
    that left empty; returns the deleted paths (relative)."""
    if not state or not state["stale_candidates"]:
        return []
    folder = Path(state["out"])
    now = folder_files(folder)
    deleted = []
    for name, before in state["stale_candidates"].items():
        if now.get(name) == before:
            (folder / name).unlink()
            deleted.append(name)
    for name in sorted({str(Path(name).parent) for name in deleted}, key=len, reverse=True):
        directory = folder / name
        while directory != folder and directory.is_dir() and not any(directory.iterdir()):
            directory.rmdir()
            directory = directory.parent
    return deleted


def refresh_files_list(out) -> None:
    """Rewrites ``run.json``'s ``files`` as the folder holds them now (after the stale
    files of an earlier run were deleted)."""
    path = Path(out) / "run.json"
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    if isinstance(document, dict):
        document["files"] = sorted({*folder_files(out), "run.json"})
        write_json(path, document)


def write_json(path, document) -> Path:
    """Writes ``document`` (non-finite floats as null) as indented JSON, atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp{os.getpid()}")
    temporary.write_text(json.dumps(json_ready(document), indent=2, sort_keys=True,
                                    allow_nan=False) + "\n", encoding="utf-8")
    os.replace(temporary, path)
    return path


def json_ready(value):
    """``value`` with numpy scalars and arrays as Python values, NaN and inf as None."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


# ----------------------------------------------------------------------------- summary


def fall_time_or_none(fell: bool, fall_time_s) -> float | None:
    """The fall time as a summary holds it: a float in seconds, None for no fall."""
    if not fell or fall_time_s is None:
        return None
    value = float(fall_time_s)
    return value if math.isfinite(value) else None


def summary_fields(*, command: str, fell, fall_time_s, fall_reason: str | None,
                   sim_time_s, wall_time_s) -> dict:
    """The :data:`SHARED_SUMMARY_KEYS` of one run, in their one form.

    Args:
        command: the subcommand name.
        fell: whether the robot fell (None where no robot is simulated).
        fall_time_s: the fall time, s (None, NaN or anything with ``fell`` false: null).
        fall_reason: why it fell (None for no fall; ignored with ``fell`` false).
        sim_time_s: simulated time at the end of the run, s (None: nothing simulated).
        wall_time_s: wall time of the run, s.
    """
    fell_value = None if fell is None else bool(fell)
    return {
        "command": command,
        "fell": fell_value,
        "fall_time_s": fall_time_or_none(bool(fell_value), fall_time_s),
        "fall_reason": (fall_reason or None) if fell_value else None,
        "sim_time_s": None if sim_time_s is None else float(sim_time_s),
        "wall_time_s": None if wall_time_s is None else float(wall_time_s),
    }


def check_summary(summary: dict) -> dict:
    """Raises ValueError when a summary breaks the shared schema; returns it.

    The shared keys are present; ``fall_time_s`` and ``fall_reason`` are null exactly
    when ``fell`` is not true; no value is a non-finite float or an empty string (absent
    is null).
    """
    missing = [key for key in SHARED_SUMMARY_KEYS if key not in summary]
    if missing:
        raise ValueError(f"summary lacks the shared keys {missing}")
    if summary["fell"] and summary["fall_time_s"] is None:
        raise ValueError("summary says fell but has no fall_time_s")
    if not summary["fell"] and summary["fall_time_s"] is not None:
        raise ValueError(f"summary says fell={summary['fell']!r} but fall_time_s="
                         f"{summary['fall_time_s']!r}")
    if bool(summary["fell"]) != (summary["fall_reason"] is not None):
        raise ValueError(f"summary says fell={summary['fell']!r} but fall_reason="
                         f"{summary['fall_reason']!r}")
    for key, value in summary.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"summary {key}={value!r} must be finite (null for none)")
        if isinstance(value, str) and not value:
            raise ValueError(f"summary {key}='' : an absent value is null, not an empty "
                             "string")
    return summary


def write_summary(out, summary: dict) -> Path:
    """Checks ``summary`` against the shared schema and writes ``out/summary.json``."""
    return write_json(Path(out) / "summary.json", check_summary(json_ready(summary)))


# ----------------------------------------------------------------------------- scenario, log


def cut_log_at(log: dict, time_s: float | None) -> dict:
    """A dict log (``times_s`` and per-sample arrays, as the reduced-model runs keep it) up
    to ``time_s`` (None: all): what summaries and figures of a fallen run use. The MPC's
    per-tick ``plan_*`` arrays are cut by ``plan_times_s``, ``footsteps`` (rows of
    touchdown time, x, y) by their touchdown time; other entries are kept."""
    if time_s is None:
        return log
    count = len(log["times_s"])
    keep = log["times_s"] <= time_s + 1e-9
    cut = {}
    for key, value in log.items():
        value = np.asarray(value)
        if value.ndim >= 1 and len(value) == count:
            value = value[keep]
        cut[key] = value
    if "plan_times_s" in log:
        planned = np.asarray(log["plan_times_s"]) <= time_s + 1e-9
        for key in ("plan_times_s", "plan_slack", "plan_solve_ms", "plan_failed"):
            if key in log and len(log[key]) == len(planned):
                cut[key] = np.asarray(log[key])[planned]
    if "footsteps" in log:
        cut["footsteps"] = log["footsteps"][log["footsteps"][:, 0] <= time_s + 1e-9]
    return cut


def write_scenario_yaml(out, scenario) -> Path:
    """Writes the resolved ``scenario`` to ``out/scenario.yaml`` (Drake's typed YAML dump;
    ``--scenario out/scenario.yaml`` runs it again)."""
    path = Path(out) / "scenario.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(scenario.to_yaml(), encoding="utf-8")
    return path


def save_log_npz(path, signals: dict, *, names: dict | None = None) -> Path:
    """Writes a dict of arrays to a compressed ``.npz`` with ``signal_names`` (every
    array's key) and, for each ``names`` entry ``key -> list of str``, an array
    ``<key>`` of those names (e.g. ``column_names_com_state``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {key: np.asarray(value) for key, value in signals.items()}
    data["signal_names"] = np.array(sorted(signals), dtype=str)
    for key, value in (names or {}).items():
        data[key] = np.array(list(value), dtype=str)
    np.savez_compressed(path, **data)
    return path


# ----------------------------------------------------------------------------- progress


def sim_progress(total_s: float, desc: str):
    """A tqdm bar over ``total_s`` simulated seconds (on stderr); its rate reads in
    simulated seconds per wall second. Update it with the simulated seconds done."""
    from tqdm import tqdm

    return tqdm(total=float(total_s), desc=desc, unit="s", unit_scale=False, leave=False,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated "
                           "[{elapsed}<{remaining}, {rate_noinv_fmt}: sim s per wall s]")


def case_progress(total: int, desc: str, initial: int = 0):
    """A tqdm bar over ``total`` sweep cases with an ETA (on stderr)."""
    from tqdm import tqdm

    return tqdm(total=int(total), initial=int(initial), desc=desc, unit="case", leave=False,
                bar_format="{desc}: {n}/{total} cases |{bar}| [{elapsed}<{remaining} ETA, "
                           "{rate_fmt}]")
