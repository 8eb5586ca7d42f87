"""The sweep output folder: the results log, the manifest, derived outputs, archiving.

See :mod:`drake_handmpc.sweeps.runner` for the folder's layout and its
resume rules.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import os
from collections.abc import Callable, Iterable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from drake_handmpc.sweeps.cases import SweepError, canonical_json

MANIFEST_FILENAME = "manifest.json"
RESULTS_FILENAME = "results.jsonl"
LOCK_FILENAME = ".sweep.lock"
ARCHIVE_DIRNAME = "previous"
FORMAT_VERSION = 1

@dataclasses.dataclass(frozen=True)
class SweepResults:
    """The recorded outcome of a sweep (the latest record of each case).

    Attributes:
        out_dir: the sweep's folder.
        manifest: the manifest dict.
        records: one record per recorded case, sorted by ``case_id``.
        n_cases: the grid size (``len(records) < n_cases`` when interrupted).
    """

    out_dir: Path
    manifest: dict
    records: tuple[dict, ...]
    n_cases: int

    @property
    def ok(self) -> list[dict]:
        """Records with status ``ok``."""
        return [r for r in self.records if r["status"] == "ok"]

    @property
    def failed(self) -> list[dict]:
        """Records with status ``failed``."""
        return [r for r in self.records if r["status"] == "failed"]

    @property
    def complete(self) -> bool:
        """Whether every case of the grid has a record."""
        return len(self.records) == self.n_cases

    def outcomes(self) -> list[dict]:
        """The deterministic part of every record, sorted by case id.

        Timings, hosts, process ids and tracebacks are left out; what remains
        (case, status, result, error type and message) is identical whatever
        the executor and the interruption history.
        """
        out = []
        for record in self.records:
            error = record.get("error") or None
            out.append(
                {
                    "case_id": record["case_id"],
                    "case": record["case"],
                    "status": record["status"],
                    "result": record["result"],
                    "error": None if error is None else {
                        "type": error["type"], "message": error["message"]
                    },
                }
            )
        return out

    def to_json(self, path) -> Path:
        """Writes :meth:`outcomes` plus the manifest to ``path`` (atomically)."""
        path = Path(path)
        document = {"manifest": self.manifest, "n_cases": self.n_cases,
                    "outcomes": self.outcomes()}
        _atomic_write_text(path, json.dumps(document, indent=1, sort_keys=True) + "\n")
        return path


def _atomic_write_text(path: Path, text: str) -> None:
    """Write to a temporary sibling, fsync, rename over ``path``, fsync the folder."""
    temporary = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(temporary, "w", encoding="utf-8") as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(temporary, path)
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def read_records(results_path) -> tuple[list[dict], int, int]:
    """Parses a results file, tolerating a torn last line.

    Returns:
        (records, n_good_bytes, n_discarded): every complete record in file
        order; the byte length of the complete part (the file is truncated to
        it before appending); how many trailing lines were discarded (0 or 1).

    Raises:
        SweepError: a line other than the last is not a valid record (that is
            corruption, not a torn write, and is not silently dropped).
    """
    path = Path(results_path)
    if not path.exists():
        return [], 0, 0
    data = path.read_bytes()
    complete_part, newline, tail = data.rpartition(b"\n")
    lines = complete_part.split(b"\n") if newline else []
    records: list[dict] = []
    good_bytes = 0
    # Bytes after the last newline are a torn write: every record is written
    # with its newline in the same write() call.
    discarded = 1 if tail else 0
    for index, line in enumerate(lines):
        try:
            record = json.loads(line.decode("utf-8"))
            valid = isinstance(record, dict) and {"case_id", "status"} <= record.keys()
        except (UnicodeDecodeError, json.JSONDecodeError):
            valid = False
        if valid:
            records.append(record)
            good_bytes += len(line) + 1
        elif index == len(lines) - 1 and not tail:
            discarded = 1  # a garbled last line (e.g. a disk that lost the tail of a block)
        else:
            raise SweepError(f"{path}: line {index + 1} is not a valid record: {line[:200]!r}")
    return records, good_bytes, discarded


def _latest_by_case(records: Iterable[dict]) -> dict[str, dict]:
    latest: dict[str, dict] = {}
    for record in records:
        latest[record["case_id"]] = record
    return latest


def load_results(out_dir) -> SweepResults:
    """Reads a sweep folder written by :func:`~drake_handmpc.sweeps.runner.run_sweep`
    (complete or not).

    Raises:
        SweepError: the folder holds no manifest, or its results are corrupt.
    """
    folder = Path(out_dir)
    manifest_path = folder / MANIFEST_FILENAME
    if not manifest_path.exists():
        raise SweepError(f"{folder} holds no {MANIFEST_FILENAME}: not a sweep folder")
    manifest = read_manifest(manifest_path)
    records, _, _ = read_records(folder / RESULTS_FILENAME)
    latest = _latest_by_case(records)
    return SweepResults(
        out_dir=folder,
        manifest=manifest,
        records=tuple(latest[k] for k in sorted(latest)),
        n_cases=int(manifest["n_cases"]),
    )


class _ResultsLog:
    """The append-only results file; this process is its only writer."""

    def __init__(self, path: Path):
        records, good_bytes, discarded = read_records(path)
        self.path = path
        self.records = records
        self.discarded_torn_lines = discarded
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)
        os.ftruncate(self._fd, good_bytes)  # drop a torn last line before appending
        os.lseek(self._fd, good_bytes, os.SEEK_SET)
        os.fsync(self._fd)
        _fsync_dir(path.parent)

    def append(self, record: dict) -> None:
        line = (canonical_json(record) + "\n").encode("utf-8")
        view = memoryview(line)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        os.fsync(self._fd)

    def close(self) -> None:
        os.close(self._fd)

def _archive(folder: Path, also: Iterable[Path] = ()) -> Path | None:
    """Moves every output of the old sweep into ``previous/<UTC time>/``.

    Everything in ``folder`` but the lock and ``previous/`` goes (manifest, results,
    and whatever a command derived from them: results.json, CSV, PNG), plus the files
    ``also`` (outputs of the sweep kept outside its folder). The derived outputs go
    first and the manifest last: a kill part-way leaves the old manifest with fewer
    outputs, never old outputs next to a new sweep.
    """
    keep = {LOCK_FILENAME, ARCHIVE_DIRNAME}
    inside = [path for path in folder.iterdir() if path.name not in keep]
    outside = [Path(path) for path in also if Path(path).exists()]
    order = {MANIFEST_FILENAME: 2, RESULTS_FILENAME: 1}
    old = outside + sorted(inside, key=lambda path: (order.get(path.name, 0), path.name))
    if not old:
        return None
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S_%fZ")
    target = folder / ARCHIVE_DIRNAME / stamp
    target.mkdir(parents=True)
    for path in old:
        name = path.name if path.parent == folder else f"{path.parent.name}_{path.name}"
        os.replace(path, target / name)
        _fsync_dir(path.parent)
    _fsync_dir(folder)
    return target


def save_figure(figure, path, lock_folder=None, **savefig_options) -> Path:
    """``figure.savefig`` as a PNG through :func:`write_derived` (atomic, under the lock)."""
    return write_derived(path, lambda temporary: figure.savefig(temporary, format="png",
                                                                **savefig_options),
                         lock_folder)


def read_manifest(path) -> dict:
    """The manifest at ``path``; a corrupt one raises SweepError with its path and line.

    Raises:
        SweepError: the file is not JSON, not a mapping, or lacks a manifest key.
    """
    path = Path(path)
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as error:
        raise SweepError(f"{path}: corrupt manifest (not UTF-8 text: {error}); rerun with "
                         "--restart to archive it and start over") from None
    except json.JSONDecodeError as error:
        raise SweepError(f"{path}: corrupt manifest, line {error.lineno} column "
                         f"{error.colno}: {error.msg}; rerun with --restart to archive it "
                         "and start over") from None
    missing = [key for key in (*_COMPARED_MANIFEST_KEYS, "n_cases")
               if not isinstance(manifest, dict) or key not in manifest]
    if missing or not isinstance(manifest.get("n_cases"), int):
        raise SweepError(f"{path}: corrupt manifest (line 1: missing or invalid "
                         f"{missing or ['n_cases']}); rerun with --restart to archive it "
                         "and start over")
    return manifest


def write_derived(path, write: Callable[[Path], Any], lock_folder=None) -> Path:
    """Writes an output derived from a sweep (results.json, CSV, PNG) atomically, while
    holding the sweep folder's lock.

    ``write(temporary_path)`` writes the file; it is then renamed over ``path``. The
    lock is that of ``lock_folder`` (default: ``path``'s folder), so a derived output
    never lands while another process runs or restarts the sweep there.

    Raises:
        SweepError: another sweep holds the folder's lock.
    """
    path = Path(path)
    folder = Path(lock_folder) if lock_folder is not None else path.parent
    folder.mkdir(parents=True, exist_ok=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock_fd = os.open(folder / LOCK_FILENAME, os.O_WRONLY | os.O_CREAT, 0o644)
    temporary = path.with_name(f".{path.name}.tmp{os.getpid()}{path.suffix}")
    try:
        try:
            fcntl.flock(lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepError(f"another sweep is running in {folder}; {path.name} was not "
                             "written") from None
        try:
            write(temporary)
            with open(temporary, "rb") as stream:
                os.fsync(stream.fileno())
            os.replace(temporary, path)
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temporary)
        _fsync_dir(path.parent)
    finally:
        os.close(lock_fd)
    return path


_COMPARED_MANIFEST_KEYS = (
    "format_version", "sweep_name", "worker", "grid_fingerprint", "scenario_fingerprint",
    "package_version",
)


def _mismatches(old: dict, new: dict) -> list[str]:
    return [
        f"{key}: recorded {old.get(key)!r}, now {new.get(key)!r}"
        for key in _COMPARED_MANIFEST_KEYS
        if old.get(key) != new.get(key)
    ]
