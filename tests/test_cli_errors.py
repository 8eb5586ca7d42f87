"""Bad input through the command line: one stderr line, exit status 2, nothing written.

Every case runs ``drake_handmpc.cli.main(argv)`` in this process (a couple go through
a real ``python -m drake_handmpc.cli`` subprocess at the end). Each asserts:

- the exit status is 2;
- stderr holds exactly one line, ``drake-handmpc COMMAND: error: ...``, and no
  traceback;
- the line names the offending flag or field (or file);
- nothing was written into ``--out`` (the folder does not exist afterwards).

A case fails if the input is accepted (a run starts: it would also take far longer
than the test), if a foreign exception escapes (a traceback, exit 1), or if the
message names something else than what the user typed.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from drake_handmpc import cli

REPOSITORY = Path(__file__).resolve().parents[1]

# YAML files the cases refer to as {tmp}/NAME.
FILES = {
    "syntax.yaml": "simulation: {duration_s: 1.0\nrobot: [\n",
    "half_a_second.yaml": "simulation:\n  duration_s: half a second\n",
    "typo.yaml": "task: stand\nsimulation:\n  time_stpe_s: 0.001\n",
    "null_robot.yaml": "robot: null\n",
    "list_for_float.yaml": "simulation:\n  duration_s: [0.5, 0.001]\n",
    "two.yaml": "first: {task: stand}\nsecond: {task: walk}\n",
    "not_a_mapping.yaml": "- 1\n- 2\n",
    "empty.yaml": "",
    "in_the_air.yaml": (
        "task: stand\nsurfaces:\n  - kind: wall\n    candidates:\n"
        "      - {name: air, position_m: [0.3, 0.0, 1.0]}\n"),
    # The probes of a first hour as a new user: each ran, hung or was silently accepted.
    "duplicate_key.yaml": "task: stand\nsimulation:\n  duration_s: 0.3\nsimulation:\n"
                          "  duration_s: 2.0\n",
    "python_tag.yaml": "task: stand\nrobot: !!python/object:builtins.dict {}\n",
    "far_start.yaml": "task: stand\ninitial_position_m: [1e308, 0]\n",
    "long_horizon.yaml": "task: stand\nmpc: {horizon_steps: 1000000}\n",
    # 2^24 copies of one mapping through nested merge keys, in 625 bytes.
    "merge_bomb.yaml": "task: stand\nsimulation: {<<: [&a0 {duration_s: 0.3}, " + ", ".join(
        f"&a{i} {{<<: [*a{i - 1}, *a{i - 1}]}}" for i in range(1, 25)) + "]}\n",
}

# (id, argv with {tmp} for the test's folder, text the error line must contain).
# Every argv gets "--out {tmp}/out" appended unless it names --out itself.
CASES = [
    # lipm-walk
    ("walk-duration-0", ["lipm-walk", "--duration", "0"], "--duration"),
    ("walk-duration-negative", ["lipm-walk", "--duration", "-1"], "--duration"),
    ("walk-duration-nan", ["lipm-walk", "--duration", "nan"], "--duration"),
    ("walk-duration-words", ["lipm-walk", "--duration", "half a second"], "--duration"),
    ("walk-push-force-negative", ["lipm-walk", "--push-force", "-5"], "--push-force"),
    ("walk-push-start-negative", ["lipm-walk", "--push-start", "-1"], "--push-start"),
    ("walk-push-direction-zero", ["lipm-walk", "--push-direction", "0", "0"],
     "--push-direction"),
    ("walk-push-direction-one", ["lipm-walk", "--push-direction", "1"], "--push-direction"),
    ("walk-push-after-the-run", ["lipm-walk", "--push-force", "10", "--duration", "1"],
     "--push-start"),
    ("walk-reach-delay-negative", ["lipm-walk", "--reach-delay-steps", "-1"],
     "--reach-delay-steps"),
    ("walk-reach-delay-horizon", ["lipm-walk", "--reach-delay-steps", "16"],
     "--reach-delay-steps"),
    ("walk-wall-zero-normal", ["lipm-walk", "--wall", "0", "0", "0.1"], "--wall"),
    ("walk-solver-label", ["lipm-walk", "--solver", "gurobi"], "--solver"),
    ("walk-velocity-count", ["lipm-walk", "--velocity", "1"], "--velocity"),
    # lipm-push
    ("push-before-its-start", ["lipm-push", "--duration", "0.5"], "--push-start"),
    ("push-past-the-end", ["lipm-push", "--push-start", "5.95"], "--push-start"),
    ("push-mu-0", ["lipm-push", "--mu", "0"], "--mu"),
    ("push-wall-at-the-robot", ["lipm-push", "--wall-y", "0.2"], "--wall-y"),
    ("push-hand-speed-0", ["lipm-push", "--hand-speed", "0"], "--hand-speed"),
    ("push-method-label", ["lipm-push", "--method", "magic"], "--method"),
    ("push-formulation-label", ["lipm-push", "--formulation", "qp3"], "--formulation"),
    ("push-duration-negative", ["lipm-push", "--push-duration", "-0.1"], "--push-duration"),
    ("push-hand-speed-without-hand", ["lipm-push", "--no-hand", "--hand-speed", "2"],
     "--hand-speed"),
    # stand / walk / reach: flags, YAML files, --set overrides
    ("stand-duration-0", ["stand", "--duration", "0"], "--duration"),
    ("stand-missing-file", ["stand", "--scenario", "{tmp}/missing.yaml"], "missing.yaml"),
    ("stand-folder-as-file", ["stand", "--scenario", "{tmp}"], "is a folder"),
    ("stand-yaml-syntax", ["stand", "--scenario", "{tmp}/syntax.yaml"], "syntax.yaml line"),
    ("stand-yaml-words-for-float", ["stand", "--scenario", "{tmp}/half_a_second.yaml"],
     "simulation.duration_s"),
    ("stand-yaml-typo", ["stand", "--scenario", "{tmp}/typo.yaml"], "simulation.time_stpe_s"),
    ("stand-yaml-null-robot", ["stand", "--scenario", "{tmp}/null_robot.yaml"], "robot"),
    ("stand-yaml-list-for-float", ["stand", "--scenario", "{tmp}/list_for_float.yaml"],
     "simulation.duration_s"),
    ("stand-yaml-not-a-mapping", ["stand", "--scenario", "{tmp}/not_a_mapping.yaml"],
     "not_a_mapping.yaml"),
    ("stand-yaml-empty", ["stand", "--scenario", "{tmp}/empty.yaml"], "empty.yaml"),
    ("stand-yaml-candidate-in-the-air", ["stand", "--scenario", "{tmp}/in_the_air.yaml"],
     "surfaces[0].candidates[0].position_m"),
    ("stand-scenario-name-not-in-file",
     ["stand", "--scenario", "{tmp}/two.yaml", "--scenario-name", "third"], "--scenario-name"),
    ("stand-scenario-name-not-shipped", ["stand", "--scenario-name", "nowhere"],
     "--scenario-name"),
    ("stand-scenario-name-empty", ["stand", "--scenario-name", ""], "--scenario-name"),
    ("set-robot-null", ["stand", "--set", "{robot: null}"], "robot"),
    ("set-empty", ["stand", "--set", ""], "--set"),
    ("set-words-for-float", ["stand", "--set", "{simulation: {duration_s: half a second}}"],
     "simulation.duration_s"),
    ("set-list-for-float", ["stand", "--set", "{simulation: {duration_s: [0.5, 0.001]}}"],
     "simulation.duration_s"),
    ("set-wrong-length", ["stand", "--set", "{surfaces: [{kind: wall, size_m: [1, 2]}]}"],
     "surfaces[0].size_m"),
    ("set-yaml-syntax", ["stand", "--set", "[1, 2"], "--set"),
    ("set-int-for-string", ["stand", "--set", "{mpc: {solver: 3}}"], "mpc.solver"),
    ("set-seed-negative", ["stand", "--set", "{simulation: {random_seed: -1}}"],
     "simulation.random_seed"),
    ("set-float-for-int", ["stand", "--set", "{simulation: {random_seed: 1.5}}"],
     "simulation.random_seed"),
    ("set-unknown-field", ["stand", "--set", "{simulation: {time_stpe_s: 0.001}}"],
     "simulation.time_stpe_s"),
    ("set-task-label", ["stand", "--set", "{task: fly}"], "task"),
    ("set-contact-model-label", ["stand", "--set", "{simulation: {contact_model: soft}}"],
     "simulation.contact_model"),
    ("set-candidate-off-the-edge",
     ["stand", "--set",
      "{surfaces: [{kind: wall, candidates: [{name: edge, position_m: [0.0, 2.0, 1.0]}]}]}"],
     "surfaces[0].candidates[0].position_m"),
    ("set-candidate-into-the-wall",
     ["stand", "--set",
      "{surfaces: [{kind: wall, candidates: [{name: inward, normal: [-1.0, 0.0, 0.0]}]}]}"],
     "surfaces[0].candidates[0].normal"),
    ("set-candidate-names-duplicated",
     ["stand", "--set", "{surfaces: [{kind: wall, candidates: [{name: a}, {name: a}]}]}"],
     "surfaces[0].candidates[1].name"),
    ("set-candidate-name-empty",
     ["stand", "--set", "{surfaces: [{kind: wall, candidates: [{name: ''}]}]}"],
     "surfaces[0].candidates[0].name"),
    ("walk-velocity-three", ["walk", "--velocity", "1", "2", "3"], "--velocity"),
    ("walk-velocity-nan", ["walk", "--velocity", "nan"], "--velocity"),
    ("reach-force-negative", ["reach", "--force", "-1"], "--force"),
    ("reach-candidate-unknown", ["reach", "--candidate", "nowhere"], "--candidate"),
    ("out-is-a-file", ["stand", "--out", "{tmp}/a_file"], "--out"),
    ("out-under-a-file", ["stand", "--out", "{tmp}/a_file/sub"], "--out"),
    ("out-unwritable", ["stand", "--out", "/proc/drake_handmpc_out"], "--out"),
    # demo
    ("demo-fps-0", ["demo", "--fps", "0"], "--fps"),
    ("demo-fps-negative", ["demo", "--fps", "-3"], "--fps"),
    ("demo-duration-0", ["demo", "--duration", "0"], "--duration"),
    ("demo-wrong-task", ["demo", "--scenario-name", "stand"], "task"),
    ("demo-set-push-negative", ["demo", "--set", "{push: {force_n: -1}}"], "push.force_n"),
    ("demo-out-is-a-file", ["demo", "--out", "{tmp}/a_file"], "--out"),
    ("demo-fps-without-animation", ["demo", "--fps", "5", "--no-animation"], "--fps"),
    ("demo-scenario-name-not-shipped", ["demo", "--scenario-name", "nowhere"],
     "--scenario-name"),
    # bench-mpc
    ("bench-mpc-repeats-0", ["bench-mpc", "--repeats", "0"], "--repeats"),
    ("bench-mpc-repeats-negative", ["bench-mpc", "--repeats", "-2"], "--repeats"),
    ("bench-mpc-duration-0", ["bench-mpc", "--duration", "0"], "--duration"),
    ("bench-mpc-push-after-the-run", ["bench-mpc", "--duration", "2", "--push-force", "50"],
     "--duration"),
    # qp-compare
    ("qp-cases-0", ["qp-compare", "--cases", "0"], "--cases"),
    ("qp-cases-negative", ["qp-compare", "--cases", "-400"], "--cases"),
    ("qp-seed-negative", ["qp-compare", "--seed", "-1"], "--seed"),
    ("qp-chunk-outer-0", ["qp-compare", "--chunk-outer", "0"], "--chunk-outer"),
    ("qp-workers-0", ["qp-compare", "--workers", "0"], "--workers"),
    ("qp-executor-label", ["qp-compare", "--executor", "cluster"], "--executor"),
    ("qp-workers-with-serial", ["qp-compare", "--executor", "serial", "--workers", "2"],
     "--workers"),
    ("qp-retry-with-restart", ["qp-compare", "--restart", "--retry-failed"], "--retry-failed"),
    # push-sweep / push-map
    ("sweep-distance-label", ["push-sweep", "--plant", "lipm", "--distances", "7"],
     "--distances"),
    ("sweep-phase-one", ["push-sweep", "--plant", "lipm", "--phases", "1.0"], "--phases"),
    ("sweep-phase-negative", ["push-sweep", "--plant", "lipm", "--phases", "-0.1"], "--phases"),
    ("sweep-force-tol-0", ["push-sweep", "--plant", "lipm", "--force-tol", "0"], "--force-tol"),
    ("sweep-settle-0", ["push-sweep", "--plant", "lipm", "--settle", "0"], "--settle"),
    ("sweep-seed-negative", ["push-sweep", "--plant", "lipm", "--seed", "-1"], "--seed"),
    ("sweep-mu-negative", ["push-sweep", "--plant", "lipm", "--mu", "-1"], "--mu"),
    ("sweep-plant-label", ["push-sweep", "--plant", "robot"], "--plant"),
    ("sweep-ray-unreachable",
     ["push-sweep", "--plant", "lipm", "--ray-address", "127.0.0.1:1"], "--ray-address"),
    ("sweep-out-is-a-file", ["push-sweep", "--plant", "lipm", "--out", "{tmp}/a_file"],
     "--out"),
    ("map-direction-nan", ["push-map", "--directions", "nan"], "--directions"),
    ("map-distance-label", ["push-map", "--distances", "3"], "--distances"),
    # bench-sweep
    ("bench-sweep-executor-label", ["bench-sweep", "--executors", "serial,gpu"],
     "--executors"),
    ("bench-sweep-n-cases-0", ["bench-sweep", "--n-cases", "0"], "--n-cases"),
    ("bench-lipm-against-no-package", ["bench-lipm", "--against", "/nonexistent_tree"],
     "--against"),
    ("bench-lipm-repeats-0", ["bench-lipm", "--repeats", "0"], "--repeats"),
    ("push-sweep-baselines-bad", ["push-sweep", "--baselines", "all"], "--baselines"),
    ("push-sweep-hand-polygon-bad", ["push-sweep", "--hand-polygon", "tiny"], "--hand-polygon"),
    ("push-sweep-stage1-sets-the-polygon",
     ["push-sweep", "--plant", "lipm", "--stage1", "{mpc: {support_polygon_scale: 0.9}}"],
     "support_polygon_scale"),
    ("push-sweep-set-stage1-group", ["push-sweep", "--plant", "lipm", "--set",
                                     "{mpc: {terminal: none}}"], "stage1"),
    ("push-sweep-set-whole-body-on-lipm",
     ["push-sweep", "--plant", "lipm", "--set",
      "{whole_body: {feedback_force_in_dynamics: measured}}"], "whole-body controller"),
    ("push-sweep-set-unknown-field",
     ["push-sweep", "--plant", "humanoid", "--set", "{whole_body: {feedback_forse: 1}}"],
     "whole_body.feedback_forse"),
    ("push-sweep-set-duplicate-key", ["push-sweep", "--plant", "humanoid", "--set",
                                      "{hand: {}, hand: {}}"], "--set"),
    ("push-sweep-grid-points-negative", ["push-sweep", "--grid-points", "-1"], "--grid-points"),
    ("bench-sweep-repeats-0", ["bench-sweep", "--repeats", "0"], "--repeats"),
    ("bench-sweep-memory-cases-few", ["bench-sweep", "--memory-cases", "5"],
     "--memory-cases"),
    ("bench-sweep-ray-without-ray", ["bench-sweep", "--executors", "serial", "--ray-address",
                                     "127.0.0.1:1"], "--ray-address"),
    ("bench-sweep-ray-unreachable", ["bench-sweep", "--ray-address", "127.0.0.1:1"],
     "--ray-address"),
    # bench-wbc
    ("bench-wbc-scenario-unknown", ["bench-wbc", "--scenarios", "nowhere"], "--scenarios"),
    ("bench-wbc-runs-0", ["bench-wbc", "--runs", "0"], "--runs"),
    ("bench-wbc-replay-ticks-0", ["bench-wbc", "--replay-ticks", "0"], "--replay-ticks"),
    ("bench-wbc-duration-0", ["bench-wbc", "--duration", "0"], "--duration"),
    # probes: raw tracebacks before
    ("miqp-seed-negative", ["bench-miqp", "--seed", "-1"], "--seed"),
    ("demo-fps-huge", ["demo", "--fps", "1e9"], "--fps"),
    ("set-3000-brackets", ["stand", "--set", "[" * 3000 + "]" * 3000], "--set"),
    ("yaml-start-off-the-ground", ["stand", "--scenario", "{tmp}/far_start.yaml"],
     "initial_position_m"),
    ("set-horizon-huge", ["stand", "--set", "{mpc: {horizon_steps: 1000000}}"],
     "mpc.horizon_steps"),
    ("yaml-horizon-huge", ["stand", "--scenario", "{tmp}/long_horizon.yaml"],
     "mpc.horizon_steps"),
    ("walk-push-force-huge", ["lipm-walk", "--push-force", "1e308"], "--push-force"),
    ("push-push-force-huge", ["lipm-push", "--push-force", "1e308"], "--push-force"),
    ("demo-set-push-huge", ["demo", "--set", "{push: {force_n: 1e308}}"], "push.force_n"),
    ("scenario-dev-zero", ["stand", "--scenario", "/dev/zero"], "/dev/zero"),
    # probes: hangs before
    ("scenario-fifo", ["stand", "--scenario", "{tmp}/fifo.yaml"], "fifo.yaml"),
    ("yaml-merge-bomb", ["demo", "--scenario", "{tmp}/merge_bomb.yaml"], "merge_bomb.yaml line"),
    # probes: silently accepted before
    ("yaml-duplicate-key", ["stand", "--scenario", "{tmp}/duplicate_key.yaml"],
     "duplicate key 'simulation'"),
    ("set-duplicate-key", ["stand", "--set", "{task: stand, task: stand}"], "duplicate key"),
    ("walk-velocity-and-set", ["walk", "--velocity", "0.1", "--set",
                               "{walk_velocity_mps: [0.2, 0.0]}"], "--velocity"),
    ("reach-force-and-set", ["reach", "--force", "20", "--set", "{hand: {reach: {force_n: 30}}}"],
     "--force"),
    ("reach-candidate-and-set", ["reach", "--candidate", "mid", "--set",
                                 "{hand: {reach: {candidate: mid}}}"], "--candidate"),
    ("stand-duration-and-set", ["stand", "--duration", "1", "--set",
                                "{simulation: {duration_s: 2}}"], "--duration"),
    ("demo-no-hand-and-set", ["demo", "--no-hand", "--set", "{hand_enabled: true}"],
     "--no-hand"),
    ("demo-duration-and-set", ["demo", "--duration", "6", "--set",
                               "{simulation: {duration_s: 7}}"], "--duration"),
    ("push-no-hand-trigger", ["lipm-push", "--no-hand", "--trigger", "dcm"], "--trigger"),
    ("push-no-hand-method", ["lipm-push", "--no-hand", "--method", "branch_and_bound"],
     "--method"),
    ("push-no-hand-formulation", ["lipm-push", "--no-hand", "--formulation", "qp2"],
     "--formulation"),
    ("push-no-hand-replanning", ["lipm-push", "--no-hand", "--replanning", "switch"],
     "--replanning"),
    ("walk-push-direction-without-force", ["lipm-walk", "--push-direction", "0", "1"],
     "--push-direction"),
    ("bench-sweep-memory-with-executors",
     ["bench-sweep", "--memory-cases", "20", "--executors", "serial"], "--executors"),
    ("bench-sweep-memory-with-n-cases", ["bench-sweep", "--memory-cases", "20", "--n-cases",
                                         "4"], "--n-cases"),
    ("bench-sweep-memory-with-workers", ["bench-sweep", "--memory-cases", "20", "--workers",
                                         "2"], "--workers"),
    ("bench-sweep-memory-duration-alone", ["bench-sweep", "--memory-duration", "2"],
     "--memory-duration"),
    ("walk-velocity-1e300", ["lipm-walk", "--velocity", "1e300", "0"], "--velocity"),
    ("walk-velocity-sideways", ["lipm-walk", "--velocity", "0", "0.5"], "--velocity"),
    ("humanoid-walk-velocity-1e9", ["walk", "--velocity", "1e9"], "--velocity"),
    ("set-walk-velocity-1e9", ["walk", "--set", "{walk_velocity_mps: [1e9, 0]}"],
     "walk_velocity_mps"),
    ("reach-force-over-the-candidate", ["reach", "--force", "1e9"], "--force"),
    ("set-reach-force-over-the-candidate", ["reach", "--set", "{hand: {reach: {force_n: 1e9}}}"],
     "reach.force_n"),
    ("sweep-tol-over-max", ["push-sweep", "--plant", "lipm", "--force-tol", "400",
                            "--force-max", "40"], "--force-tol"),
    ("sweep-force-max-huge", ["push-sweep", "--plant", "lipm", "--force-max", "1e308"],
     "--force-max"),
    ("miqp-methods-empty", ["bench-miqp", "--methods", ","], "--methods"),
    ("sweep-stage1-duplicate-key", ["push-sweep", "--plant", "lipm", "--stage1",
                                    "{mpc: {terminal: none}, mpc: {}}"], "--stage1"),
    ("stand-runs-the-reach-scenario", ["stand", "--scenario-name", "reach"],
     "--scenario-name 'reach' has task='reach'"),
    ("walk-runs-the-stand-scenario", ["walk", "--scenario-name", "stand"],
     "--scenario-name 'stand'"),
    ("out-empty", ["stand", "--out", ""], "--out ''"),
    ("out-empty-equals", ["lipm-walk", "--out="], "--out ''"),
    # probes: an error that named something else
    ("walk-wall-offset-huge", ["lipm-walk", "--wall", "0", "1", "1e300"], "--wall"),
    ("push-wall-y-huge", ["lipm-push", "--wall-y", "1e300"], "--wall-y"),
    ("yaml-python-tag", ["stand", "--scenario", "{tmp}/python_tag.yaml"],
     "python_tag.yaml line 2: tag '!!python/object"),
    # the command line itself
    ("unknown-command", ["fly"], "fly"),
    ("unknown-flag", ["stand", "--bogus"], "--bogus"),
]


def _argv(template: list[str], tmp_path: Path) -> list[str]:
    argv = [part.replace("{tmp}", str(tmp_path)) for part in template]
    if "--out" not in argv and argv[0] != "fly" and not any(
            part.startswith("--out=") for part in argv):
        argv += ["--out", str(tmp_path / "out")]
    return argv


@pytest.fixture
def bad_inputs_folder(tmp_path):
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "a_file").write_text("not a folder\n")
    os.mkfifo(tmp_path / "fifo.yaml")  # opening it would block until a writer comes
    return tmp_path


def test_at_least_sixty_bad_inputs_across_the_commands():
    commands = {argv[0] for _, argv, _ in CASES}
    assert len(CASES) >= 60
    assert {"lipm-walk", "lipm-push", "stand", "walk", "reach", "demo", "bench-mpc",
            "qp-compare", "push-sweep", "push-map", "bench-sweep", "bench-wbc"} <= commands


@pytest.mark.parametrize("template, named", [case[1:] for case in CASES],
                         ids=[case[0] for case in CASES])
def test_bad_input_is_one_line_exit_2_and_nothing_written(template, named, bad_inputs_folder,
                                                          capsys, monkeypatch):
    tmp_path = bad_inputs_folder
    monkeypatch.chdir(tmp_path)  # an empty --out must not write here either
    before = sorted(path.name for path in tmp_path.iterdir())
    code = cli.main(_argv(template, tmp_path))
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == 2, captured.err
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    assert lines[0].startswith("drake-handmpc"), lines[0]
    assert ": error: " in lines[0], lines[0]
    assert named in lines[0], lines[0]
    assert not (tmp_path / "out").exists()
    assert sorted(path.name for path in tmp_path.iterdir()) == before
    assert (tmp_path / "a_file").read_text() == "not a folder\n"


def test_the_error_line_names_the_command(bad_inputs_folder, capsys):
    assert cli.main(["bench-mpc", "--repeats", "0", "--out", str(bad_inputs_folder / "o")]) == 2
    assert capsys.readouterr().err.startswith("drake-handmpc bench-mpc: error: argument "
                                              "--repeats: '0'")
    assert cli.main(["lipm-push", "--duration", "0.5", "--out",
                     str(bad_inputs_folder / "o")]) == 2
    assert capsys.readouterr().err.startswith("drake-handmpc lipm-push: error: --push-start")


def test_help_still_exits_0(capsys):
    assert cli.main(["--help"]) == 0
    assert "--debug" in capsys.readouterr().out


def _subprocess(argv, cwd):
    environment = dict(os.environ, PYTHONPATH=str(REPOSITORY))
    return subprocess.run([sys.executable, "-m", "drake_handmpc.cli", *argv], cwd=cwd,
                          env=environment, capture_output=True, text=True, timeout=300)


def test_real_entry_point_prints_one_line_and_exits_2(bad_inputs_folder):
    out = bad_inputs_folder / "out"
    completed = _subprocess(["stand", "--set", "{robot: null}", "--out", str(out)],
                            bad_inputs_folder)
    assert completed.returncode == 2, completed.stderr
    assert completed.stderr.splitlines() == [
        "drake-handmpc stand: error: --set: robot must be a mapping of RobotConfig fields, "
        "got null"]
    assert not out.exists()
    completed = _subprocess(["qp-compare", "--seed", "-1", "--out", str(out)], bad_inputs_folder)
    assert completed.returncode == 2
    assert len(completed.stderr.splitlines()) == 1 and "--seed" in completed.stderr
    assert not out.exists()


def test_debug_adds_the_traceback(bad_inputs_folder):
    out = bad_inputs_folder / "out"
    completed = _subprocess(["--debug", "stand", "--scenario",
                             str(bad_inputs_folder / "syntax.yaml"), "--out", str(out)],
                            bad_inputs_folder)
    assert completed.returncode == 2
    assert "Traceback" in completed.stderr and "ConfigError" in completed.stderr
    assert completed.stderr.splitlines()[-1].startswith("drake-handmpc stand: error: ")
    assert not out.exists()
