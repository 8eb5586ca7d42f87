"""The sweep runner: executors agree, interrupted sweeps resume exactly, failures are recorded.

The workers are real (drake_handmpc.sweeps.workers): a Drake LIPM
closed loop with a bisection on the push force, a numpy preview controller,
and one that ends its process abruptly.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.sweeps import (
    ExecutorUnavailableError,
    SweepError,
    SweepMismatchError,
    load_results,
    make_case,
    read_records,
    run_sweep,
    runner,
    workers,
)
from drake_handmpc.sweeps import cases as sweep_cases
from drake_handmpc.sweeps import executors as sweep_executors
from drake_handmpc.sweeps import results as sweep_results
from drake_handmpc.sweeps.push_protocol import bisect_max_force, bisection_steps

PREVIEW = "drake_handmpc.sweeps.workers:lipm_preview_tracking"
PUSH = "drake_handmpc.sweeps.workers:capture_point_push"

# Small Drake grid: 1.5 s simulated per push, 5 N bisection tolerance -> about 8
# simulations of ~20 ms per case.
PUSH_GRID = [
    {"support_half_width_m": a, "sim_duration_s": 1.5, "force_tol_n": 5.0}
    for a in (0.06, 0.1)
] + [{"support_half_width_m": 0.08, "push_duration_s": 0.05, "sim_duration_s": 1.5,
      "force_tol_n": 5.0}]


def raw_ids(folder: Path) -> list[str]:
    records, _, discarded = read_records(folder / sweep_results.RESULTS_FILENAME)
    assert discarded == 0
    return [r["case_id"] for r in records]


# --------------------------------------------------------------------------- cases


@dataclasses.dataclass(frozen=True)
class _Point:
    x: float
    label: str


def test_case_ids_follow_content_only():
    assert make_case({"a": 1, "b": [1, 2]}).case_id == make_case({"b": [1, 2], "a": 1}).case_id
    assert make_case({"a": 1}).case_id != make_case({"a": 1.0}).case_id  # content, exactly
    assert make_case(_Point(0.5, "p")).params == {"x": 0.5, "label": "p"}
    with pytest.raises(ConfigError, match="JSON"):
        make_case({"x": float("nan")})
    with pytest.raises(ConfigError, match="twice"):
        sweep_cases.normalize_cases([{"x": 1}, {"x": 1}])
    with pytest.raises(ConfigError, match="top-level"):
        sweep_cases.worker_reference(lambda case: case)
    with pytest.raises(ConfigError, match="no 'missing'"):
        sweep_cases.worker_reference("drake_handmpc.sweeps.workers:missing")


# --------------------------------------------------------------------------- executors


@pytest.fixture(scope="module")
def push_reference(tmp_path_factory):
    """The serial run of PUSH_GRID, the reference every executor must reproduce."""
    folder = tmp_path_factory.mktemp("push_serial")
    return run_sweep(PUSH_GRID, PUSH, folder, executor="serial", progress=False).outcomes()


def test_serial_and_process_pool_give_identical_results(push_reference, tmp_path):
    results = run_sweep(PUSH_GRID, PUSH, tmp_path, executor="process", workers=2,
                        progress=False)
    assert results.complete and not results.failed
    assert results.outcomes() == push_reference  # exact: same code, same floats


def test_ray_local_gives_identical_results(push_reference, tmp_path):
    try:
        import ray  # noqa: F401
    except ImportError:
        pytest.skip("ray not installed: pip install .[cluster]")
    # run_sweep starts a local Ray with ray.init(num_cpus=2) and shuts it down.
    results = run_sweep(PUSH_GRID, PUSH, tmp_path, executor="ray", workers=2, progress=False)
    assert results.outcomes() == push_reference


def test_ray_missing_refused_before_anything_is_written(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` raise ImportError
    out = tmp_path / "never"
    with pytest.raises(ExecutorUnavailableError, match=r"pip install .*\[cluster\]"):
        run_sweep([{"n_steps": 5}], PREVIEW, out, executor="ray", progress=False)
    assert not out.exists()


# --------------------------------------------------------------------------- the Drake worker


def _exact_zoh_survives(params: dict, force: float) -> bool:
    """Independent of Drake: the same loop stepped with the exact ZOH discretization."""
    m, h = params["mass_kg"], params["com_height_m"]
    a, k, dt = params["support_half_width_m"], params["gain_per_s"], params["control_period_s"]
    omega = math.sqrt(GRAVITY / h)
    M = np.zeros((4, 4))
    M[:2, :2] = [[0.0, 1.0], [omega**2, 0.0]]
    M[:2, 2:] = [[0.0, 0.0], [-(omega**2), 1.0 / m]]
    E = scipy.linalg.expm(M * dt)
    Ad, Bd = E[:2, :2], E[:2, 2:]
    x = np.zeros(2)
    n_push = round(params["push_duration_s"] / dt)
    for step in range(round(params["sim_duration_s"] / dt)):
        u = workers.capture_point_zmp(x[0], x[1], omega, k, a)
        x = Ad @ x + Bd @ [u, force if step < n_push else 0.0]
    return abs(x[0] + x[1] / omega) < a


def test_push_worker_matches_exact_discretization_and_closed_form():
    case = PUSH_GRID[1]
    params = workers._push_params(case)
    result = workers.capture_point_push(case)
    bound = workers.bang_bang_max_force(62.5, 0.78, 0.1, 0.1)
    reference, _ = bisect_max_force(lambda f: _exact_zoh_survives(params, f), 0.0, 1.5 * bound,
                                    tol=params["force_tol_n"], check_lo=False)
    # Both bisections bracket the true threshold f* from below within tol = 5 N.
    assert abs(result["max_force_n"] - reference) <= params["force_tol_n"]
    # The finite-gain controller starts unsaturated, so it survives less than
    # the bang-bang bound (263.3 N here), but within 5 %: it saturates after
    # xi > a / (1 + k/w) = 0.1 / 6.6 m, a few ms into the push.
    assert result["bang_bang_force_n"] == pytest.approx(bound)
    assert 0.95 * bound <= result["max_force_n"] <= bound


# --------------------------------------------------------------------------- failures


def test_failing_case_is_recorded_and_others_complete(tmp_path):
    grid = workers.preview_grid(4, 50, failing=1)
    results = run_sweep(grid, PREVIEW, tmp_path, executor="process", workers=2, progress=False)
    assert results.complete and len(results.ok) == 4
    (failed,) = results.failed
    assert failed["error"]["type"] == "ConfigError"
    assert "com_height_m=-0.5" in failed["error"]["message"]
    assert "Traceback" in failed["error"]["traceback"]
    # A resume keeps it failed; --retry-failed reruns it (and only it).
    run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False)
    assert len(raw_ids(tmp_path)) == 5
    again = run_sweep(grid, PREVIEW, tmp_path, executor="serial", retry_failed=True,
                      progress=False)
    assert raw_ids(tmp_path)[-1] == failed["case_id"] and len(raw_ids(tmp_path)) == 6
    assert again.outcomes() == results.outcomes()


def test_worker_process_death_is_isolated_to_its_case(tmp_path):
    grid = [{"value": i} for i in range(5)] + [{"value": 99, "exit": True},
                                               {"value": 98, "return_nan": True}]
    worker = "drake_handmpc.sweeps.workers:misbehaving_worker"
    results = run_sweep(grid, worker, tmp_path, executor="process", workers=2, progress=False)
    assert results.complete
    assert sorted(r["result"]["value"] for r in results.ok) == [0, 1, 2, 3, 4]
    errors = {r["case"]["value"]: r["error"] for r in results.failed}
    assert errors[99]["type"] == "WorkerDied"
    assert errors[98]["type"] == "TypeError" and "not exact JSON" in errors[98]["message"]


def test_submit_to_a_pool_broken_between_waits_recovers(tmp_path):
    # The race the sweep can meet: a worker dies after the last wait() and before the next
    # submit(), so the pool refuses the submit before any future has reported the death.
    worker = "drake_handmpc.sweeps.workers:misbehaving_worker"
    backend = sweep_executors._ProcessBackend(worker, 1, "spawn", sweep_executors._StopFlag())
    try:
        backend.submit(sweep_cases.make_case({"value": 99, "exit": True}))
        deadline = time.monotonic() + 60.0
        while not backend._pool._broken and time.monotonic() < deadline:
            time.sleep(0.05)  # the worker has not died yet: wait for it (spawn is slow)
        assert backend._pool._broken, "the exiting worker never broke the pool"
        backend.submit(sweep_cases.make_case({"value": 7}))  # must not raise BrokenProcessPool
        records = []
        while backend.in_flight() and time.monotonic() < deadline:
            records.extend(backend.wait())
    finally:
        backend.close()
    by_value = {r["case"]["value"]: r for r in records}
    assert sorted(by_value) == [7, 99]
    assert by_value[99]["error"]["type"] == "WorkerDied"
    assert by_value[7]["status"] == "ok" and by_value[7]["result"] == {"value": 7}


# --------------------------------------------------------------------------- manifest


def test_changed_grid_or_scenario_refused_unless_restart(tmp_path):
    grid = workers.preview_grid(3, 20)
    run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False, sweep_fingerprint="A")
    before = (tmp_path / sweep_results.RESULTS_FILENAME).read_bytes()
    with pytest.raises(SweepMismatchError, match="grid_fingerprint.*--restart"):
        run_sweep(grid[:2], PREVIEW, tmp_path, executor="serial", progress=False,
                  sweep_fingerprint="A")
    with pytest.raises(SweepMismatchError, match="scenario_fingerprint"):
        run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False,
                  sweep_fingerprint="B")
    assert (tmp_path / sweep_results.RESULTS_FILENAME).read_bytes() == before  # refused, untouched
    # The same grid in another order is the same sweep: nothing to redo.
    run_sweep(grid[::-1], PREVIEW, tmp_path, executor="serial", progress=False,
              sweep_fingerprint="A")
    assert len(raw_ids(tmp_path)) == 3
    results = run_sweep(grid[:2], PREVIEW, tmp_path, executor="serial", progress=False,
                        sweep_fingerprint="A", restart=True)
    assert results.complete and results.n_cases == 2 and len(raw_ids(tmp_path)) == 2
    (archived,) = (tmp_path / sweep_results.ARCHIVE_DIRNAME).iterdir()
    assert (archived / sweep_results.RESULTS_FILENAME).read_bytes() == before


def test_torn_trailing_record_is_discarded_and_redone(tmp_path):
    grid = workers.preview_grid(4, 20)
    complete = run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False)
    path = tmp_path / sweep_results.RESULTS_FILENAME
    data = path.read_bytes()
    last_start = data.rstrip(b"\n").rfind(b"\n") + 1
    path.write_bytes(data[: last_start + 40])  # a kill 40 bytes into the last record
    records, good, discarded = read_records(path)
    assert len(records) == 3 and good == last_start and discarded == 1
    assert not load_results(tmp_path).complete
    resumed = run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False)
    assert resumed.outcomes() == complete.outcomes()
    assert sorted(raw_ids(tmp_path)) == sorted(r["case_id"] for r in complete.records)
    # Corruption anywhere but the end is not a torn write: refused, not dropped.
    lines = path.read_bytes().split(b"\n")
    path.write_bytes(b"\n".join([lines[0], b"{garbage"] + lines[1:]))
    with pytest.raises(SweepError, match="line 2"):
        run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False)


# --------------------------------------------------------------------------- signals


N_SIGNAL_CASES = 16
SIGNAL_STEPS = 6000  # ~0.08 s per case on this machine, 1.3 s per run


@pytest.fixture(scope="module")
def preview_reference(tmp_path_factory):
    grid = workers.preview_grid(N_SIGNAL_CASES, SIGNAL_STEPS, failing=1)
    folder = tmp_path_factory.mktemp("preview_serial")
    return run_sweep(grid, PREVIEW, folder, executor="serial", progress=False).outcomes()


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state != "Z"  # a zombie has exited


def _demo_command(out: Path) -> list[str]:
    return [sys.executable, "-m", "drake_handmpc.sweeps.workers", "--out", str(out),
            "--n-cases", str(N_SIGNAL_CASES), "--n-steps", str(SIGNAL_STEPS), "--failing", "1",
            "--workers", "2", "--no-progress"]


@pytest.mark.parametrize(
    "executor, signal_number",
    [("process", signal.SIGINT), ("process", signal.SIGTERM), ("process", signal.SIGKILL),
     ("serial", signal.SIGINT)],
    ids=["process-SIGINT", "process-SIGTERM", "process-SIGKILL", "serial-SIGINT"],
)
def test_killed_sweep_resumes_to_the_same_results(executor, signal_number, preview_reference,
                                                  tmp_path):
    results_path = tmp_path / sweep_results.RESULTS_FILENAME
    # Files, not pipes: after a SIGKILL the orphaned pool workers would hold a pipe open.
    with open(tmp_path / "stderr.txt", "w") as stderr_file:
        command = _demo_command(tmp_path) + ["--executor", executor]
        if executor == "serial":  # --workers is refused there: serial runs one case at a time
            index = command.index("--workers")
            del command[index:index + 2]
        process = subprocess.Popen(command,
                                   stdout=subprocess.DEVNULL, stderr=stderr_file)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and process.poll() is None:
            if results_path.exists() and results_path.read_bytes().count(b"\n") >= 3:
                break
            time.sleep(0.02)
        assert process.poll() is None, "the sweep ended before it could be interrupted"
        pool_pids = _children(process.pid)
        assert pool_pids or executor == "serial", "the pool workers should be running"
        process.send_signal(signal_number)
        process.wait(timeout=60)
    stderr = (tmp_path / "stderr.txt").read_text()
    if signal_number == signal.SIGKILL:
        assert process.returncode == -signal.SIGKILL
        # The orphaned pool workers notice within their 0.5 s watchdog period.
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and any(_alive(pid) for pid in pool_pids):
            time.sleep(0.1)
        assert not any(_alive(pid) for pid in pool_pids)
    else:
        assert process.returncode == 128 + signal_number
        assert "rerun the same command to resume" in stderr
    interrupted = read_records(results_path)[0]
    assert 3 <= len(interrupted) < N_SIGNAL_CASES + 1
    rerun = subprocess.run(_demo_command(tmp_path), capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    ids = raw_ids(tmp_path)
    assert len(ids) == len(set(ids)) == N_SIGNAL_CASES + 1  # no duplicate, none missing
    assert load_results(tmp_path).outcomes() == preview_reference


# --------------------------------------------------------------------------- bisection


def test_bisection_finds_threshold_of_monotone_predicate():
    rng = np.random.default_rng(7)
    for threshold in rng.uniform(10.0, 390.0, size=20):
        calls = []

        def survives(force, threshold=threshold, calls=calls):
            calls.append(force)
            return force <= threshold

        value, history = bisect_max_force(survives, 0.0, 400.0, tol=0.5)
        # Brute force on a 0.5 N grid: the answer is within one grid cell below f*.
        assert threshold - 0.5 <= value <= threshold
        assert survives(value)
        # lo, hi, then ceil(log2(400 / 0.5)) = 10 halvings.
        assert len(history) == 2 + bisection_steps(0.0, 400.0, 0.5) == 12
        assert [h["force_n"] for h in history] == calls[:-1]


def test_bisection_edges_and_non_monotone_predicate():
    value, history = bisect_max_force(lambda f: True, 0.0, 100.0, tol=1.0)
    assert value == 100.0 and all(h["survived"] for h in history)  # censored at hi
    with pytest.raises(SweepError, match="below the range"):
        bisect_max_force(lambda f: False, 0.0, 100.0, tol=1.0)
    value, history = bisect_max_force(lambda f: f <= 30.0, 0.0, 100.0, tol=1.0, max_iter=2)
    assert value == 25.0 and len(history) == 4  # stopped by max_iter, bracket [25, 50]

    # Survived on [0, 20] and [60, 70]: bisection lands on *a* transition.
    def islands(force):
        return force <= 20.0 or 60.0 <= force <= 70.0

    value, history = bisect_max_force(islands, 0.0, 100.0, tol=0.1)
    assert islands(value) and not islands(value + 0.1)
    for bad in ({"lo": 1.0, "hi": 1.0}, {"tol": 0.0}, {"hi": float("nan")}, {"max_iter": 0}):
        kwargs = {"lo": 0.0, "hi": 10.0, "tol": 1.0, "max_iter": 5, **bad}
        with pytest.raises(ConfigError):
            bisect_max_force(lambda f: True, **kwargs)


# --------------------------------------------------------------------------- CLI plumbing


def test_cli_flags_map_to_run_sweep_arguments():
    parser = argparse.ArgumentParser()
    runner.add_executor_arguments(parser)
    assert runner.sweep_kwargs_from_args(parser.parse_args([])) == {
        "executor": "process", "workers": None, "ray_address": None, "restart": False,
        "retry_failed": False, "progress": True,
    }
    args = parser.parse_args(["--ray-address", "auto", "--workers", "8", "--restart",
                              "--no-progress"])
    assert runner.sweep_kwargs_from_args(args) == {
        "executor": "ray", "workers": 8, "ray_address": "auto", "restart": True,
        "retry_failed": False, "progress": False,
    }
    retry = parser.parse_args(["--retry-failed"])
    assert runner.sweep_kwargs_from_args(retry)["retry_failed"] is True
    with pytest.raises(ConfigError, match="--retry-failed"):  # nothing to retry
        runner.sweep_kwargs_from_args(parser.parse_args(["--restart", "--retry-failed"]))
    with pytest.raises(ConfigError, match="--workers 2 is not used by --executor serial"):
        runner.sweep_kwargs_from_args(parser.parse_args(["--executor", "serial",
                                                         "--workers", "2"]))
    with pytest.raises(SystemExit):  # argparse refuses it, naming the flag
        parser.parse_args(["--workers", "0"])
    args.workers = 0  # a namespace built by hand is checked too
    with pytest.raises(ConfigError, match="--workers=0"):
        runner.sweep_kwargs_from_args(args)


def test_results_json_written_from_the_log(tmp_path):
    results = run_sweep(workers.preview_grid(2, 10), PREVIEW, tmp_path / "s", executor="serial",
                        progress=False, sweep_name="demo")
    document = json.loads(results.to_json(tmp_path / "results.json").read_text())
    assert document["manifest"]["sweep_name"] == "demo"
    assert document["outcomes"] == results.outcomes()
    assert sorted(os.listdir(tmp_path / "s")) == [".sweep.lock", "manifest.json", "results.jsonl"]


def test_bench_sweep_writes_table_json_and_figure(tmp_path, monkeypatch, capsys):
    from drake_handmpc.experiments import bench_sweep

    monkeypatch.setitem(sys.modules, "ray", None)  # the Ray column must say why it is empty
    parser = argparse.ArgumentParser()
    bench_sweep.add_arguments(parser)
    args = parser.parse_args(["--out", str(tmp_path), "--n-cases", "2", "--repeats", "1",
                              "--workers", "2", "--no-progress"])
    assert bench_sweep.run(args) == 0
    document = json.loads((tmp_path / "results.json").read_text())
    assert document["executors"]["ray"] == {"status": "skipped: ray not installed"}
    for name in ("serial", "process"):
        row = document["executors"][name]
        assert row["identical_to_first"] and row["cases_per_s_median"] > 0
    assert len(document["outcomes"]) == 2
    assert (tmp_path / "cases_per_second.png").stat().st_size > 0
    assert "skipped: ray not installed" in capsys.readouterr().out


def test_second_signal_abandons_cases_in_flight(tmp_path):
    # Cases of ~6 s each (400000 preview steps): none can finish between the
    # two signals, so nothing is recorded and the driver exits without waiting.
    command = [sys.executable, "-m", "drake_handmpc.sweeps.workers", "--out",
               str(tmp_path), "--n-cases", "4", "--n-steps", "400000", "--workers", "2",
               "--no-progress"]
    with open(tmp_path / "stderr.txt", "w") as stderr_file:
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr_file)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and len(_children(process.pid)) < 2:
            time.sleep(0.05)
        pool_pids = _children(process.pid)
        time.sleep(0.5)  # let the workers pick up their first case
        process.send_signal(signal.SIGTERM)
        time.sleep(0.3)
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=60)
    assert process.returncode == 128 + signal.SIGTERM
    assert "rerun the same command to resume" in (tmp_path / "stderr.txt").read_text()
    assert read_records(tmp_path / sweep_results.RESULTS_FILENAME)[0] == []
    deadline = time.monotonic() + 10.0  # terminated workers are reaped by then
    while time.monotonic() < deadline and any(_alive(pid) for pid in pool_pids):
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in pool_pids)


def test_pool_that_cannot_start_is_an_error_not_failed_cases(tmp_path):
    # Spawned workers re-import the main module; a script read from stdin has none.
    script = (
        "from drake_handmpc.sweeps import run_sweep\n"
        f"run_sweep([{{'value': 1}}], "
        f"'drake_handmpc.sweeps.workers:misbehaving_worker', {str(tmp_path)!r}, "
        "executor='process', workers=1, progress=False)\n"
    )
    completed = subprocess.run([sys.executable], input=script, capture_output=True, text=True,
                               timeout=120)
    assert completed.returncode != 0
    assert "workers die before running any case" in completed.stderr
    assert read_records(tmp_path / sweep_results.RESULTS_FILENAME)[0] == []


def test_concurrent_sweep_in_the_same_folder_is_refused(tmp_path):
    import fcntl

    grid = workers.preview_grid(1, 5)
    run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False)
    with open(tmp_path / sweep_results.LOCK_FILENAME, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running sweep holds it
        with pytest.raises(SweepError, match="another sweep is running"):
            run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False)


# ----------------------------------------------------------- folders that tell the truth


def _complete_sweep_with_outputs(folder: Path, n_cases: int = 3) -> list[str]:
    """A finished preview sweep plus the outputs a command derives from it."""
    results = run_sweep(workers.preview_grid(n_cases, 10), PREVIEW, folder, executor="serial",
                        progress=False, sweep_name="old")
    results.to_json(folder / "results.json")
    sweep_results.write_derived(folder / "old.csv", lambda path: path.write_text("a,b\n1,2\n"))
    sweep_results.write_derived(folder / "old.png", lambda path: path.write_bytes(b"\x89PNG old"))
    return sorted(path.name for path in folder.iterdir() if not path.name.startswith("."))


def test_killed_restart_leaves_no_output_of_the_old_sweep(tmp_path, monkeypatch):
    """A restart killed after its first new case: the folder holds only the new, partial
    sweep; every file of the old one (manifest, records, results.json, CSV, PNG) is in
    previous/. Fails if any old output is left beside the new manifest."""
    old_files = _complete_sweep_with_outputs(tmp_path)
    assert old_files == ["manifest.json", "old.csv", "old.png", "results.json",
                         "results.jsonl"]
    appended = []
    real_append = sweep_results._ResultsLog.append

    def append_then_die(self, record):
        real_append(self, record)
        appended.append(record["case_id"])
        raise KeyboardInterrupt  # the process is killed here, mid-sweep

    monkeypatch.setattr(sweep_results._ResultsLog, "append", append_then_die)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(workers.preview_grid(4, 12), PREVIEW, tmp_path, executor="serial",
                  restart=True, progress=False, sweep_name="new")
    left = sorted(path.name for path in tmp_path.iterdir() if not path.name.startswith("."))
    assert left == ["manifest.json", "previous", "results.jsonl"]
    assert json.loads((tmp_path / "manifest.json").read_text())["sweep_name"] == "new"
    assert raw_ids(tmp_path) == appended  # one new record, none of the old
    (archive,) = (tmp_path / "previous").iterdir()
    assert sorted(path.name for path in archive.iterdir()) == old_files
    assert json.loads((archive / "manifest.json").read_text())["sweep_name"] == "old"
    assert (archive / "old.png").read_bytes() == b"\x89PNG old"
    # Reading the partial folder says so.
    monkeypatch.undo()
    partial = load_results(tmp_path)
    assert not partial.complete and partial.n_cases == 4 and len(partial.records) == 1


def test_restart_archives_outputs_kept_outside_the_folder(tmp_path):
    chunks = tmp_path / "chunks"
    run_sweep(workers.preview_grid(2, 10), PREVIEW, chunks, executor="serial", progress=False)
    (tmp_path / "results.json").write_text("{}\n")
    run_sweep(workers.preview_grid(3, 10), PREVIEW, chunks, executor="serial", progress=False,
              restart=True, outputs=[tmp_path / "results.json"])
    assert not (tmp_path / "results.json").exists()
    (archive,) = (chunks / "previous").iterdir()
    assert (archive / f"{tmp_path.name}_results.json").read_text() == "{}\n"


@pytest.mark.parametrize("text, line", [
    ('{"format_version": 1,\n "sweep_name": "x",\n garbage\n', 3),
    ("[1, 2, 3]\n", 1),
    ('{"format_version": 1}\n', 1),
])
def test_corrupt_manifest_refused_with_path_and_line_then_recovered_by_restart(
        tmp_path, text, line):
    grid = workers.preview_grid(2, 10)
    run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False)
    manifest = tmp_path / sweep_results.MANIFEST_FILENAME
    manifest.write_text(text)
    for call in (lambda: run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False),
                 lambda: load_results(tmp_path)):
        with pytest.raises(SweepError, match=rf"{manifest}: corrupt manifest.*line {line}"):
            call()
    assert manifest.read_text() == text  # refused, not touched
    results = run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False,
                        restart=True)
    assert results.complete and not results.failed
    (archive,) = (tmp_path / "previous").iterdir()
    assert (archive / sweep_results.MANIFEST_FILENAME).read_text() == text


def test_corrupt_results_file_refused_before_any_write_then_recovered(tmp_path):
    grid = workers.preview_grid(3, 10)
    run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False)
    results_path = tmp_path / sweep_results.RESULTS_FILENAME
    lines = results_path.read_text().splitlines()
    lines[1] = "{not json"
    corrupt = "\n".join(lines) + "\n"
    results_path.write_text(corrupt)
    with pytest.raises(SweepError, match=rf"{results_path}: line 2 is not a valid record"):
        run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False)
    assert results_path.read_text() == corrupt
    results = run_sweep(grid, PREVIEW, tmp_path, executor="serial", progress=False,
                        restart=True)
    assert results.complete and len(raw_ids(tmp_path)) == 3


class _UnreachableRay:
    """Stands in for the ``ray`` module: every connection attempt fails as Ray's does."""

    def __init__(self):
        self.attempts = []

    def is_initialized(self):
        return False

    def init(self, address=None, **options):
        self.attempts.append(address)
        raise ConnectionError(f"Could not find any running Ray instance at {address}")

    def shutdown(self):
        pass


def test_unreachable_ray_address_refused_before_anything_is_written(tmp_path, monkeypatch):
    fake = _UnreachableRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    out = tmp_path / "never"
    with pytest.raises(ExecutorUnavailableError,
                       match=r"--ray-address '10\.0\.0\.1:6379': cannot reach"):
        run_sweep(workers.preview_grid(2, 10), PREVIEW, out, executor="ray",
                  ray_address="10.0.0.1:6379", progress=False)
    assert fake.attempts == ["10.0.0.1:6379"]
    assert not out.exists()
    # An existing sweep folder is left exactly as it was.
    run_sweep(workers.preview_grid(2, 10), PREVIEW, out, executor="serial", progress=False)
    before = {path.name: path.read_bytes() for path in out.iterdir() if path.is_file()}
    with pytest.raises(ExecutorUnavailableError):
        run_sweep(workers.preview_grid(2, 10), PREVIEW, out, executor="ray",
                  ray_address="10.0.0.1:6379", progress=False, restart=True)
    assert {path.name: path.read_bytes() for path in out.iterdir() if path.is_file()} == before
    assert not (out / "previous").exists()


def test_unreachable_ray_through_the_command_line(tmp_path, monkeypatch, capsys):
    from drake_handmpc import cli

    monkeypatch.setitem(sys.modules, "ray", _UnreachableRay())
    out = tmp_path / "out"
    code = cli.main(["push-sweep", "--plant", "lipm", "--ray-address", "10.0.0.1:6379",
                     "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1 and "--ray-address" in err[0] and "cannot reach" in err[0]
    assert not out.exists()


def test_derived_outputs_are_atomic_and_wait_for_the_lock(tmp_path):
    import fcntl

    target = tmp_path / "results.json"
    target.write_text("old\n")

    def fails_half_way(path):
        path.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        sweep_results.write_derived(target, fails_half_way)
    assert target.read_text() == "old\n"  # the old file, whole
    assert sorted(path.name for path in tmp_path.iterdir()) == [".sweep.lock", "results.json"]
    lock = os.open(tmp_path / sweep_results.LOCK_FILENAME, os.O_WRONLY | os.O_CREAT)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a sweep is running here
        with pytest.raises(SweepError, match="another sweep is running"):
            sweep_results.write_derived(target, lambda path: path.write_text("new\n"))
        assert target.read_text() == "old\n"
    finally:
        os.close(lock)
    sweep_results.write_derived(target, lambda path: path.write_text("new\n"))
    assert target.read_text() == "new\n"
