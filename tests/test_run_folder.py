"""Runs stop at a fall, and run folders describe themselves.

The monitor (:class:`drake_handmpc.stations.falls.FallStop`) on tiny diagrams whose fall time is
known in closed form; the stop on the reduced plant through ``lipm-walk``; the
capture-point sweep worker's verdicts with the stop against an independent exact
discretization run to the end; and every fast command's output folder (``run.json``,
``scenario.yaml`` where a scenario applies, the shared summary keys, named ``log.npz``
columns), run in-process through ``drake_handmpc.cli.main``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, Integrator

from drake_handmpc.cli import COMMANDS, EXIT_CODE_EPILOG, main
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.running import run_folder
from drake_handmpc.stations.falls import FALL_STOP_MARGIN_S, FallStop

# ---------------------------------------------------------------------------------------
# The monitor.


def _ramp():
    """x(t) = t: a constant 1 into an integrator; returns (diagram, integrator)."""
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([1.0]))
    integrator = builder.AddSystem(Integrator(1))
    builder.Connect(source.get_output_port(), integrator.get_input_port())
    return builder.Build(), integrator


def test_fall_stop_ends_the_run_a_margin_after_the_first_checked_fallen_time():
    """x(t) = t "falls" once x > 0.505: the first check after that is the first step at or
    past t = 0.51 (steps of at most 1 ms); the run must end 0.2 s later, not at the 2 s
    asked for. Fails if the monitor checks off its period (0.506), ignores the margin, or
    does not stop."""
    diagram, integrator = _ramp()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_maximum_step_size(0.001)
    context = integrator.GetMyContextFromRoot(simulator.get_mutable_context())
    stop = FallStop(lambda _root: integrator.get_output_port().Eval(context)[0] > 0.505,
                    diagram, check_period_s=0.01)
    simulator.set_monitor(stop)
    simulator.Initialize()
    status = simulator.AdvanceTo(2.0)
    assert status.reason() == status.ReturnReason.kReachedTerminationCondition
    assert stop.stopped and 0.51 - 1e-9 <= stop.fall_time_s <= 0.511 + 1e-9
    # The stop is the first step ending at or after fall + 0.2 s.
    end = simulator.get_context().get_time()
    stop_time = stop.fall_time_s + FALL_STOP_MARGIN_S
    assert stop_time - 1e-9 <= end <= stop_time + 0.001 + 1e-9


def test_fall_stop_leaves_a_run_without_a_fall_alone():
    diagram, integrator = _ramp()
    simulator = Simulator(diagram)
    stop = FallStop(lambda _root: False, diagram, check_period_s=0.01)
    simulator.set_monitor(stop)
    simulator.AdvanceTo(1.0)
    assert not stop.stopped and stop.fall_time_s is None
    assert simulator.get_context().get_time() == pytest.approx(1.0)


class _LatchAt(LeafSystem):
    """A flag a periodic (0.1 s) discrete update raises at the first update at or after
    ``time_s`` and keeps, like the reduced plant's fall latch."""

    def __init__(self, time_s):
        super().__init__()
        self._flag = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(0.1, 0.0, self._update)
        self._time_s = time_s

    def _update(self, context, state):
        flag = context.get_discrete_state(self._flag).get_value()[0]
        raised = flag > 0.5 or context.get_time() >= self._time_s - 1e-12
        state.get_mutable_vector(self._flag).SetFromVector([1.0 if raised else 0.0])

    def flag(self, context):
        return context.get_discrete_state(self._flag).get_value()[0]


def test_latched_fall_time_is_the_update_that_raised_the_flag():
    """The update at t = 0.3 s raises the flag; it shows after the step that began there
    (at 0.4 s here), so a latched FallStop must report 0.3 s and stop at 0.3 + 0.2 s.
    An unlatched one would say 0.4 s."""
    system = _LatchAt(0.25)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    stop = FallStop(lambda _root: system.flag(context) > 0.5, system, latched=True)
    simulator.set_monitor(stop)
    simulator.AdvanceTo(3.0)
    assert stop.fall_time_s == pytest.approx(0.3, abs=1e-9)
    assert context.get_time() == pytest.approx(0.3 + FALL_STOP_MARGIN_S, abs=1e-9)


# ---------------------------------------------------------------------------------------
# The stop in the sweep worker and on the reduced plant.


def _exact_survives(params, force):
    """Independent reference: the LIPM under the 1 kHz capture-point law, stepped exactly
    (matrix exponential of the zero-order hold) to the end of the run, no stop."""
    from scipy.linalg import expm

    from drake_handmpc.sweeps import workers

    omega = math.sqrt(GRAVITY / params["com_height_m"])
    dt = params["control_period_s"]
    a_matrix = np.array([[0.0, 1.0], [omega**2, 0.0]])
    b_matrix = np.array([[0.0, 0.0], [-(omega**2), 1.0 / params["mass_kg"]]])
    block = np.zeros((4, 4))
    block[:2, :2], block[:2, 2:] = a_matrix * dt, b_matrix * dt
    exponential = expm(block)
    ad, bd = exponential[:2, :2], exponential[:2, 2:]
    x = np.zeros(2)
    n_push = round(params["push_duration_s"] / dt)
    for step in range(round(params["sim_duration_s"] / dt)):
        u = workers.capture_point_zmp(x[0], x[1], omega, params["gain_per_s"],
                                      params["support_half_width_m"])
        x = ad @ x + bd @ [u, force if step < n_push else 0.0]
    return abs(x[0] + x[1] / omega) < params["support_half_width_m"]


@pytest.mark.parametrize("force_n", [200.0, 245.0, 255.0, 262.0, 300.0, 400.0])
def test_capture_point_worker_stops_fallen_runs_with_the_verdict_of_the_full_run(force_n):
    """Around the survivable force (about 255-263 N, the bang-bang bound 263.3 N), the
    verdict with the stop equals that of an exact discretization run to the end; a
    fallen run ends early (its capture point left the support, it cannot come back)."""
    from drake_handmpc.sweeps import workers

    params = workers._push_params({})
    result = workers.simulate_push(params, force_n)
    assert result["survived"] == _exact_survives(params, force_n)
    if result["survived"]:
        assert result["fall_time_s"] is None
    else:
        assert result["fall_time_s"] < params["sim_duration_s"] - 0.5
        assert abs(result["final_capture_point_m"]) > params["support_half_width_m"]


# ---------------------------------------------------------------------------------------
# Run folders.


def _read(out, name):
    return json.loads((out / name).read_text())


def _check_run_json(out, command, seed):
    record = _read(out, "run.json")
    assert set(run_folder.RUN_JSON_KEYS) <= set(record), record
    assert record["command"] == command and record["seed"] == seed
    assert record["command_line"][:2] == ["drake-handmpc", command]
    assert record["drake_version"] not in ("", None) and record["exit_code"] == 0
    assert record["start_time_utc"].endswith("Z") and record["wall_time_s"] > 0.0


def _check_summary(out, command):
    summary = _read(out, "summary.json")
    run_folder.check_summary(summary)
    assert summary["command"] == command
    return summary


def test_lipm_walk_with_a_10_ns_push_stops_at_its_fall_near_the_start(tmp_path):
    """100 N for 0.1 s (10 N s) toward a no-step line 0.12 m beside the stance: the feet
    cannot step out, the plant's latch rises, and the run must stop 0.2 s later with
    the CoM within 2 m of its start (before the stop, it ran off by kilometres). Exit 0:
    a fall is a result."""
    out = tmp_path / "lipm_walk"
    assert main(["lipm-walk", "--duration", "6", "--push-force", "100", "--push-duration",
                 "0.1", "--push-direction", "0", "1", "--wall", "0", "-1", "-0.12",
                 "--out", str(out)]) == 0
    summary = _check_summary(out, "lipm-walk")
    assert summary["fell"] and summary["fall_reason"] == "capture_point"
    assert summary["sim_time_s"] == pytest.approx(summary["fall_time_s"] + FALL_STOP_MARGIN_S,
                                                  abs=0.011)
    with np.load(out / "log.npz") as log:
        com = log["com_state"]
        assert np.linalg.norm(com[-1, :2] - com[0, :2]) < 2.0
        assert log["times_s"][-1] <= summary["sim_time_s"] + 1e-9
        assert "com_state" in log["signal_names"]
        assert list(log["column_names_com_state"][:2]) == ["com_x_m", "com_y_m"]
    _check_run_json(out, "lipm-walk", None)
    assert not (out / "scenario.yaml").exists()  # no scenario: flags only


def test_lipm_push_folder(tmp_path):
    out = tmp_path / "lipm_push"
    assert main(["lipm-push", "--duration", "2.5", "--no-hand", "--out", str(out)]) == 0
    summary = _check_summary(out, "lipm-push")
    # The hand is disabled: no contact, so the contact metrics are null (never 0).
    assert summary["max_hand_force_n"] is None and summary["max_hand_normal_force_n"] is None
    assert summary["fall_reason"] is None or summary["fell"]
    _check_run_json(out, "lipm-push", None)
    with np.load(out / "log.npz") as log:
        assert set(log["signal_names"]) >= {"com", "hand_force_true", "fallen"}


def test_stand_folder_has_the_resolved_scenario_and_named_columns(tmp_path):
    """The scenario.yaml a run writes loads back into the same scenario, with the seed
    from --set; log.npz names every column of q, v and the actuation."""
    from drake_handmpc.experiments.humanoid_runs import make_scenario
    from drake_handmpc.scenarios.scenario import load_scenario

    out = tmp_path / "stand"
    assert main(["stand", "--duration", "0.05", "--set", "{simulation: {random_seed: 5}}",
                 "--out", str(out), "--no-progress"]) == 0
    summary = _check_summary(out, "stand")
    assert summary["fell"] is False and summary["fall_time_s"] is None
    _check_run_json(out, "stand", 5)
    expected = make_scenario("stand", overrides="{simulation: {random_seed: 5}}",
                             duration_s=0.05)
    assert load_scenario(out / "scenario.yaml") == expected
    with np.load(out / "log.npz") as log:
        assert len(log["position_names"]) == log["q"].shape[1]
        assert len(log["velocity_names"]) == log["v"].shape[1]
        assert len(log["actuator_names"]) == log["actuation"].shape[1] > 0
        assert len(set(log["position_names"])) == len(log["position_names"])
        assert "q" in log["signal_names"] and "times_s" not in log["signal_names"]


def test_a_command_without_its_own_run_json_gets_one_from_the_command_line(tmp_path):
    out = tmp_path / "bench_mpc"
    assert main(["bench-mpc", "--duration", "1", "--repeats", "1", "--out", str(out)]) == 0
    _check_run_json(out, "bench-mpc", None)
    # ... and the shared summary keys: no single robot run, so no fall verdict.
    summary = _check_summary(out, "bench-mpc")
    assert summary["fell"] is None and summary["sim_time_s"] is None
    assert summary["wall_time_s"] > 0.0


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_states_the_exit_code_rule_in_its_help(command, capsys):
    assert main([command, "--help"]) == 0  # main returns argparse's exit status
    text = " ".join(capsys.readouterr().out.split())
    assert " ".join(EXIT_CODE_EPILOG.split()) in text
    assert EXIT_CODE_EPILOG == run_folder.EXIT_CODE_EPILOG


# ---------------------------------------------------------------------------------------
# The summary schema.


def test_summary_schema_refuses_sentinels_and_missing_keys():
    good = run_folder.summary_fields(command="x", fell=False, fall_time_s=float("nan"),
                                     fall_reason="", sim_time_s=1.0, wall_time_s=2.0)
    assert good["fall_time_s"] is None and good["fall_reason"] is None  # null, never ""
    run_folder.check_summary(good)
    with pytest.raises(ValueError, match="fall_reason"):
        run_folder.check_summary({**good, "fall_reason": ""})
    with pytest.raises(ValueError, match="fall_reason"):
        run_folder.check_summary({**good, "fell": True, "fall_time_s": 1.0})
    with pytest.raises(ValueError, match="empty string"):
        run_folder.check_summary({**good, "chosen_contact": ""})
    with pytest.raises(ValueError, match="fall_time_s"):
        run_folder.check_summary({**good, "fall_time_s": -1.0})
    with pytest.raises(ValueError, match="fall_time_s"):
        run_folder.check_summary({**good, "fell": True})
    with pytest.raises(ValueError, match="finite"):
        run_folder.check_summary({**good, "max_slack_m": float("nan")})
    with pytest.raises(ValueError, match="shared keys"):
        run_folder.check_summary({"fell": False})


def test_a_true_hand_force_far_above_the_candidate_limit_is_flagged():
    """Hand-made log: the true force along the chosen candidate's normal at 0.5, 2.0 and
    1.6 times its max_normal_force_n while IN_CONTACT, and 9 times it while IDLE (not a
    planned contact: not judged). The largest ratio is 2.0; two samples exceed 1.5x."""
    from types import SimpleNamespace

    from drake_handmpc.hand.command import HandMode
    from drake_handmpc.running.closed_loop import force_limit_metrics
    from drake_handmpc.scenarios.scenario import load_scenario

    scenario = load_scenario(None, "default")
    candidate = scenario.surfaces[0].candidates[0]
    normal = scenario.surfaces[0].candidate_normal_W(candidate)
    limit = candidate.max_normal_force_n
    multiples = np.array([0.0, 0.5, 2.0, 1.6, 9.0])
    log = SimpleNamespace(
        hand_mode=np.array([0, 1, 1, 1, 0], dtype=float) * float(HandMode.IN_CONTACT),
        chosen_contact=np.array([-1.0, 0.0, 0.0, 0.0, 0.0]),
        hand_force_true=np.outer(multiples * limit, normal))
    metrics = force_limit_metrics(scenario, log)
    assert metrics["hand_normal_force_max_over_limit"] == pytest.approx(2.0)
    assert metrics["hand_force_over_limit_samples"] == 2
    assert len(metrics["warnings"]) == 1 and candidate.name in metrics["warnings"][0]
    # No contact at all: nothing judged, null ratio, no warning.
    idle = SimpleNamespace(hand_mode=np.zeros(5), chosen_contact=-np.ones(5),
                           hand_force_true=log.hand_force_true)
    assert force_limit_metrics(scenario, idle) == {
        "hand_normal_force_max_over_limit": None, "hand_force_over_limit_samples": 0,
        "warnings": []}


# ---------------------------------------------------------------------------------------
# Output folders that never mix.


def _hashes(folder):
    """Every file under ``folder`` -> the SHA-256 of its bytes."""
    import hashlib

    return {path.relative_to(folder).as_posix(): hashlib.sha256(path.read_bytes()).hexdigest()
            for path in sorted(folder.rglob("*")) if path.is_file()}


def _demo_folder(folder):
    """A folder as ``demo`` leaves it: run.json and summary.json written by the package's
    own writers (command 'demo'), and stand-in bytes for the log, a figure and the video."""
    from argparse import Namespace

    folder.mkdir()
    for name, data in (("log.npz", b"npz bytes"), ("fig5.png", b"png bytes"),
                       ("demo.mp4", b"mp4 bytes")):
        (folder / name).write_bytes(data)
    run_folder.write_summary(folder, run_folder.summary_fields(
        command="demo", fell=False, fall_time_s=None, fall_reason=None, sim_time_s=6.0,
        wall_time_s=60.0))
    run_folder.write_run_json(folder, Namespace(command="demo", argv=["demo"]), seed=0)
    return folder


@pytest.mark.parametrize("argv", [
    ["push-sweep", "--plant", "lipm"], ["lipm-walk", "--duration", "0.3"],
    ["lipm-push", "--duration", "2"], ["stand", "--duration", "0.05"], ["bench-mpc"],
    ["qp-compare", "--cases", "400"], ["bench-sweep", "--memory-cases", "11"]],
    ids=lambda argv: argv[0])
def test_a_command_refuses_a_demo_folder_and_leaves_it_byte_identical(argv, tmp_path, capsys):
    folder = _demo_folder(tmp_path / "demo")
    before = _hashes(folder)
    assert main([*argv, "--out", str(folder)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "holds a run of 'demo'" in lines[0] and "--overwrite" in lines[0]
    assert _hashes(folder) == before


def test_reruns_replace_their_own_run_and_overwrite_replaces_a_foreign_folder(
        tmp_path, capsys, monkeypatch):
    """The rule of README's "Run folders", on lipm-walk (0.3 s runs):
    its own folder is replaced by a rerun (a file of the old run it does not write again is
    deleted); a file no run wrote makes the folder foreign, refused byte-identical unless
    --overwrite, which deletes it at the end; run.json lists exactly what the folder holds."""
    out = tmp_path / "walk"
    command = ["lipm-walk", "--duration", "0.3", "--out", str(out)]
    assert main(command) == 0
    listed = _read(out, "run.json")["files"]
    assert listed == sorted(_hashes(out)) and "log.npz" in listed
    # A file an earlier run of the same command wrote and this one does not: deleted.
    (out / "old_figure.png").write_bytes(b"from an earlier run")
    record = _read(out, "run.json")
    run_folder.write_json(out / "run.json", {**record, "files": [*listed, "old_figure.png"]})
    assert main(command) == 0
    assert not (out / "old_figure.png").exists()
    assert _read(out, "run.json")["files"] == sorted(_hashes(out))
    # A file no run wrote: refused, nothing touched.
    (out / "notes.txt").write_text("mine\n")
    before = _hashes(out)
    capsys.readouterr()
    assert main(command) == 2
    assert "'notes.txt'" in capsys.readouterr().err
    assert _hashes(out) == before
    # ... unless told to replace it.
    assert main([*command, "--overwrite"]) == 0
    assert not (out / "notes.txt").exists()
    assert _read(out, "run.json")["files"] == sorted(_hashes(out))
    # --overwrite never empties the current folder.
    work = tmp_path / "work"
    work.mkdir()
    (work / "thesis.tex").write_text("keep\n")
    monkeypatch.chdir(work)
    assert main(["lipm-walk", "--duration", "0.3", "--out", ".", "--overwrite"]) == 2
    assert "current folder" in capsys.readouterr().err
    assert (work / "thesis.tex").read_text() == "keep\n"


def test_a_sweep_rerun_into_its_own_folder_resumes(tmp_path):
    """qp-compare (one 400-case chunk through the sweep runner): the rerun is accepted and
    resumes (its one chunk recorded once), even when the first run wrote no run.json (an
    interrupted sweep, recognised by its manifest)."""
    out = tmp_path / "qp"
    command = ["qp-compare", "--cases", "400", "--executor", "serial", "--out", str(out)]
    assert main(command) == 0
    (out / "run.json").unlink()
    assert main(command) == 0
    assert len((out / "chunks" / "results.jsonl").read_text().splitlines()) == 1
