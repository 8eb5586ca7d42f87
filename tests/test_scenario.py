"""Scenarios: loading and validation, the diagram's pieces, and short closed-loop runs."""

import dataclasses
import json

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_handmpc.core.contacts import ContactCandidate
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.hand.command import HandMode
from drake_handmpc.hand.reach import ReachCommander, minimum_jerk
from drake_handmpc.running.run_log import SimulationLog
from drake_handmpc.running.simulation import build_diagram, simulate
from drake_handmpc.scenarios.scenario import list_scenarios, load_scenario
from drake_handmpc.stations import falls
from drake_handmpc.stations.sources import ComStateEstimator

SHIPPED = sorted(list_scenarios())
HUMANOID_SHIPPED = [name for name in SHIPPED
                    if load_scenario(scenario_name=name).plant == "humanoid"]


def test_registry_lists_the_shipped_scenarios():
    assert {"stand", "walk_in_place", "reach", "default"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads_and_validates(name):
    scenario = load_scenario(scenario_name=name)
    assert scenario.name == name
    assert scenario.validate() is scenario


def test_layers_file_child_and_inline_override(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(
        "first: {name: first, task: stand, simulation: {duration_s: 3.0}}\n"
        "second: {name: second, task: walk, walk_velocity_mps: [0.1, 0.0]}\n"
    )
    scenario = load_scenario(path, "second", "{simulation: {random_seed: 5}}")
    assert scenario.name == "second" and scenario.task == "walk"
    assert scenario.walk_velocity_mps == [0.1, 0.0]
    assert scenario.simulation.random_seed == 5
    assert scenario.simulation.duration_s == 2.0  # the dataclass default survives


@pytest.mark.parametrize(
    "override, field",
    [
        ("{simulation: {plant_config: {time_step: .nan}}}", "simulation.plant_config.time_step"),
        ("{simulation: {plant_config: {contact_model: soft}}}",
         "simulation.plant_config.contact_model"),
        # A key the schema does not have (one of an earlier release, too): unknown.
        ("{simulation: {time_step_s: 0.001}}", "unknown field simulation.time_step_s"),
        ("{simulation: {hand_force_noise_std_n: -1.0}}", "simulation.hand_force_noise_std_n"),
        ("{simulation: {hand_force_bias_n: [0, .inf, 0]}}", "simulation.hand_force_bias_n"),
        ("{simulation: {random_seed: -3}}", "simulation.random_seed"),
        ("{task: fly}", "task"),
        ("{push: {direction: [0.0, 0.0]}}", "push.direction"),
        ("{push: {force_n: -10.0}}", "push.force_n"),
        ("{mpc: {horizon_steps: 0}}", "mpc.horizon_steps"),
        ("{robot: {mass_kg: .nan}}", "robot.mass_kg"),
        ("{whole_body: {com: {kp: -1.0}}}", "whole_body.com.kp"),
        ("{surfaces: [{kind: wall, size_m: [0.1, -1.0, 2.0]}]}", "surfaces[0].size_m"),
        ("{surfaces: [{kind: wall, yaw_rad: .nan}]}", "surfaces[0].yaw_rad"),
        ("{surfaces: [{kind: wall, candidates: [{name: a, mu: -1.0}]}]}",
         "surfaces[0].candidates[0].mu"),
        ("{surfaces: [{kind: wall, candidates: [{name: a, normal: [0, 0, 0]}]}]}",
         "surfaces[0].candidates[0].normal"),
        ("{surfaces: [{kind: wall, candidates: [{name: a, position_m: [0, 0, 5.0]}]}]}",
         "surfaces[0].candidates[0].position_m"),
        ("{surfaces: [{kind: wall, candidates: [{name: a}, {name: a}]}]}",
         "surfaces[0].candidates[1].name"),
        # Keys the schema does not have and kinds nobody registered: one line each.
        ("{wall: {friction_mu: 0.5}}", "unknown field wall (not in Scenario)"),
        ("{surfaces: [{kind: trampoline}]}", "'trampoline' is not a surface kind; known: ['box'"),
        ("{surfaces: [{position_m: [0, 1]}]}", "no 'kind'"),
        ("{surfaces: [{kind: wall, name: a}, {kind: box, name: a}]}", "surfaces[1].name"),
        ("{surfaces: [{kind: wall, candidates: [{name: a}]}, "
         "{kind: box, candidates: [{name: a, position_m: [0, 0, 0.5]}]}]}", "unique across"),
        ("{reach: {force_n: .nan}}", "reach.force_n"),
        ("{reach: {candidate: nowhere}}", "nowhere"),
        ("{initial_position_m: [0.0]}", "initial_position_m"),
    ],
)
def test_bad_values_raise_config_error_naming_the_field(override, field):
    with pytest.raises(ConfigError) as error:
        load_scenario(scenario_name="reach", scenario_text=override)
    assert field in str(error.value)


def test_unknown_fields_and_names_are_config_errors():
    with pytest.raises(ConfigError, match="unknown"):
        load_scenario(scenario_name="stand", scenario_text="{simulation: {time_stpe_s: 1}}")
    for text in ("{simulation: {duration_s: abc}}", "{simulation: {random_seed: 1.5}}",
                 "{surfaces: [{kind: wall, candidates: {name: a}}]}", "[1, 2]"):
        with pytest.raises(ConfigError, match="scenario_text"):
            load_scenario(scenario_name="stand", scenario_text=text)
    with pytest.raises(ConfigError, match="not shipped"):
        load_scenario(scenario_name="no_such_scenario")


def test_wall_surface_and_candidates_where_the_config_says():
    scenario = load_scenario(scenario_name="reach")
    diagram, handles = build_diagram(scenario)
    context = diagram.CreateDefaultContext()
    query = handles.scene_graph.get_query_output_port().Eval(
        handles.scene_graph.GetMyContextFromRoot(context))
    inspector = query.inspector()
    wall_ids = {g for g in inspector.GetAllGeometryIds() if inspector.GetName(g).endswith(
        "wall_collision")}
    assert len(wall_ids) == 1
    (wall_id,) = wall_ids
    for candidate in scenario.surfaces[0].contact_candidates():
        # On the surface (distance 0), and 0.1 m out along its normal is 0.1 m away
        # (the box is 3 m wide and 2 m tall, so the face is the nearest feature).
        for offset in (0.0, 0.1):
            point = candidate.position + offset * candidate.normal
            distances = {d.id_G: d.distance for d in query.ComputeSignedDistanceToPoint(point)}
            assert distances[wall_id] == pytest.approx(offset, abs=1e-9)
    # The reach scenario's wall stands at y = -0.65 facing +y.
    np.testing.assert_allclose(scenario.surfaces[0].contact_candidates()[0].normal, [0, 1, 0],
                               atol=1e-12)
    # Footstep half-plane: n . p >= n . p_wall + 0.35, i.e. y >= -0.65 + 0.35.
    (plane,) = scenario.environment().no_step_half_planes()
    np.testing.assert_allclose(plane.normal_xy, [0.0, 1.0], atol=1e-12)
    assert plane.offset_m == pytest.approx(-0.30, abs=1e-12)
    # The welded wall is massless: the plant's total mass is the robot's.
    plant_context = handles.plant.GetMyContextFromRoot(context)
    assert handles.plant.CalcTotalMass(plant_context) == pytest.approx(62.5, abs=1e-9)


def test_push_force_on_the_torso_only_inside_its_window():
    scenario = load_scenario(
        scenario_name="stand",
        scenario_text="{push: {force_n: 80.0, start_s: 0.5, duration_s: 0.2, "
                      "direction: [0.0, -2.0]}}",
    )
    diagram, handles = build_diagram(scenario)
    context = handles.push.CreateDefaultContext()
    torso = handles.plant.GetBodyByName("torso")
    for time_s, expected in ((0.49, 0.0), (0.5, 80.0), (0.69, 80.0), (0.7, 0.0)):
        context.SetTime(time_s)
        (applied,) = handles.push.get_spatial_forces_output_port().Eval(context)
        assert applied.body_index == torso.index()
        np.testing.assert_allclose(applied.F_Bq_W.translational(), [0.0, -expected, 0.0])
        np.testing.assert_allclose(applied.F_Bq_W.rotational(), np.zeros(3))
        np.testing.assert_allclose(applied.p_BoBq_B, torso.default_com())


def test_com_estimator_matches_finite_differences():
    scenario = load_scenario(scenario_name="stand")
    _, handles = build_diagram(scenario)
    plant = handles.plant
    estimator = ComStateEstimator(plant)
    context = estimator.CreateDefaultContext()
    plant_context = plant.CreateDefaultContext()
    rng = np.random.default_rng(11)
    q = handles.q0.copy()
    q[7:] += rng.uniform(-0.3, 0.3, size=q.size - 7)
    v = rng.normal(0.0, 0.5, size=plant.num_velocities())
    estimator.get_robot_state_input_port().FixValue(context, np.concatenate([q, v]))
    com_state = estimator.get_com_state_output_port().Eval(context)
    plant.SetPositions(plant_context, q)
    np.testing.assert_allclose(com_state[:3],
                               plant.CalcCenterOfMassPositionInWorld(plant_context))
    # Central difference of the CoM along q(t) with qdot = N(q) v; h = 1e-6 gives
    # O(h^2) ~ 1e-12 truncation and ~1e-10 rounding.
    plant.SetVelocities(plant_context, v)
    qdot = plant.MapVelocityToQDot(plant_context, v)
    h = 1e-6

    def com_at(qq):
        plant.SetPositions(plant_context, qq)
        return plant.CalcCenterOfMassPositionInWorld(plant_context)

    # The quaternion part of q +- h qdot leaves the unit sphere by O(h^2): harmless here.
    numeric = (com_at(q + h * qdot) - com_at(q - h * qdot)) / (2 * h)
    np.testing.assert_allclose(com_state[3:], numeric, atol=1e-7)


def test_minimum_jerk_blend():
    assert minimum_jerk(-1.0) == 0.0 and minimum_jerk(2.0) == 1.0
    assert minimum_jerk(0.5) == pytest.approx(0.5)
    # Zero slope at both ends: finite differences with h = 1e-6 (slope ~ 30 s^2 h^2).
    h = 1e-6
    assert (minimum_jerk(h) - minimum_jerk(0.0)) / h < 1e-9
    assert (minimum_jerk(1.0) - minimum_jerk(1.0 - h)) / h < 1e-9


def _commander():
    candidate = ContactCandidate.from_normal([0.3, -0.6, 1.1], [0.0, 1.0, 0.0], 1.0, 200.0,
                                             "wall")
    commander = ReachCommander(candidate, hand_radius_m=0.04, press_depth_m=0.01,
                               force_n=30.0, start_s=0.1, approach_s=0.5, hold_s=0.4)
    simulator = Simulator(commander)
    context = simulator.get_mutable_context()
    return commander, candidate, simulator, context


def test_reach_commander_modes():
    commander, candidate, simulator, context = _commander()
    n, p_WC = candidate.normal, candidate.position
    palm0 = np.array([0.25, -0.3, 0.8])
    commander.get_hand_position_input_port().FixValue(context, palm0)
    contact_port = commander.get_hand_contact_input_port()
    contact_port.FixValue(context, [0.0])

    def read():
        return commander.get_hand_command_output_port().Eval(context)

    def palm_target(command):  # what the contact phase makes of the surface target
        return command.target_W + (0.04 - 0.01) * n

    simulator.AdvanceTo(0.05)
    assert read().mode == HandMode.IDLE
    simulator.AdvanceTo(0.1005)
    command = read()
    assert command.mode == HandMode.REACHING and command.candidate is candidate
    np.testing.assert_allclose(palm_target(command), palm0, atol=1e-6)  # where the palm is
    simulator.AdvanceTo(0.35)  # half way (t = 0.25 of 0.5 s): the minimum-jerk midpoint
    np.testing.assert_allclose(read().target_W, 0.5 * (p_WC + palm0 - 0.03 * n), atol=1e-3)
    simulator.AdvanceTo(0.9)  # approach over, no touch reported: still reaching
    command = read()
    assert command.mode == HandMode.REACHING and np.all(command.force_desired_W == 0.0)
    np.testing.assert_allclose(command.target_W, p_WC, atol=1e-12)
    contact_port.FixValue(context, [1.0])  # the contact phase reports the touch
    simulator.AdvanceTo(0.9005)
    command = read()
    assert command.mode == HandMode.IN_CONTACT
    np.testing.assert_allclose(command.force_desired_W, 30.0 * n, atol=1e-12)
    contact_time = 0.9
    simulator.AdvanceTo(contact_time + 0.4005)
    command = read()
    assert command.mode == HandMode.RELEASING and np.all(command.force_desired_W == 0.0)
    simulator.AdvanceTo(contact_time + 0.4 + 0.5 + 0.0015)
    assert read().mode == HandMode.IDLE
    contact_port.FixValue(context, [0.0])
    simulator.AdvanceTo(contact_time + 2.0)
    assert read().mode == HandMode.IDLE  # done for good: no second reach


def test_fall_from_log():
    t = np.arange(5) * 0.1
    assert falls.fell_from_log([0.8] * 5, [0] * 5, t) == (False, None)
    assert falls.fell_from_log([0.8, 0.8, 0.5, 0.4, 0.3], [0] * 5, t) == (True, 0.2)
    assert falls.fell_from_log([0.8] * 5, [0, 0, 0, 1, 0], t) == (True, pytest.approx(0.3))
    assert falls.fell_from_log([0.8, np.nan, 0.8, 0.8, 0.8], [0] * 5, t)[0]
    # Outside the judged window the fall is not counted.
    assert falls.fell_from_log([0.8, 0.8, 0.5, 0.4, 0.3], [0] * 5, t, window=(0.0, 0.15)) == (
        False, None)


def _assert_logs_equal(a: SimulationLog, b: SimulationLog):
    for name in ("times_s", "q", "v", "com", "com_desired", "hand_force_measured",
                 "actuation", "fall_signals", "footstep"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("name", HUMANOID_SHIPPED)
def test_every_scenario_simulates_finite_and_deterministic(name):
    text = "{simulation: {duration_s: 0.2, hand_force_noise_std_n: 1.0, random_seed: 3}}"
    scenario = load_scenario(scenario_name=name, scenario_text=text)
    first = simulate(scenario)
    second = simulate(load_scenario(scenario_name=name, scenario_text=text))
    assert first.error is None
    assert first.times_s[-1] == pytest.approx(0.2)
    for array in (first.q, first.v, first.com, first.actuation, first.hand_force_measured):
        assert np.all(np.isfinite(array))
    assert not first.fell
    _assert_logs_equal(first, second)


def test_the_reduced_shipped_scenarios_run_finite_and_deterministic():
    from drake_handmpc.experiments.lipm_walk import run_lipm_walk

    assert sorted(set(SHIPPED) - set(HUMANOID_SHIPPED)) == ["lipm_push", "lipm_walk"]
    text = "{simulation: {duration_s: 0.3}}"
    first = simulate(load_scenario(scenario_name="lipm_push", scenario_text=text))
    second = simulate(load_scenario(scenario_name="lipm_push", scenario_text=text))
    assert not first.fell
    arrays = {item.name: getattr(first, item.name) for item in dataclasses.fields(first)
              if isinstance(getattr(first, item.name), np.ndarray)}
    assert {"com", "foot_state", "hand_force_true", "plan_slack"} <= set(arrays)
    for key, values in arrays.items():
        assert np.all(np.isfinite(values)), key
        if key != "plan_solve_ms":  # wall-clock solve times
            np.testing.assert_array_equal(values, getattr(second, key), err_msg=key)
    first, second = (run_lipm_walk(scenario=load_scenario(scenario_name="lipm_walk",
                                                          scenario_text=text))
                     for _ in range(2))
    assert not first["summary"]["fell"]
    for key, values in first["log"].items():
        assert np.all(np.isfinite(values)), key
        if key != "plan_solve_ms":  # wall-clock solve times
            np.testing.assert_array_equal(values, second["log"][key], err_msg=key)


def test_log_round_trips_through_npz(tmp_path):
    log = simulate(load_scenario(scenario_name="stand",
                                 scenario_text="{simulation: {duration_s: 0.05}}"))
    loaded = SimulationLog.load_npz(log.save_npz(tmp_path / "log.npz"))
    _assert_logs_equal(log, loaded)
    assert loaded.scenario_name == "stand" and loaded.fell is False
    assert loaded.qp_solves == log.qp_solves


@pytest.mark.slow
def test_short_walk_in_place_stays_up_and_steps_on_plan():
    """Through the first full step (single support 1.1-2.1 s, touchdown at 2.0 s + 0.1 s)."""
    from drake_handmpc.experiments.humanoid_runs import summarize

    log = simulate(load_scenario(scenario_name="walk_in_place",
                                 scenario_text="{simulation: {duration_s: 2.4}}"))
    summary = summarize(log)
    assert not summary["fell"] and summary["qp_failures"] == 0
    assert summary["footstep_count"] >= 1
    # The bounds: footstep error <= 2 cm, CoM tracking RMS <= 2 cm.
    assert summary["footstep_error_max_m"] <= 0.02
    assert summary["com_tracking_rms_m"] <= 0.02
    # The swing foot really lifted (apex 6 cm planned; above 2 cm at some point).
    assert np.max(log.sole_positions[:, 1, 2]) > 0.02


@pytest.mark.slow
def test_short_reach_holds_the_force_without_slipping():
    """Reach faster than the shipped scenario; judge 0.3 s after contact.

    Physical checks, none of which Drake's Coulomb model guarantees: the normal force
    within 10 % of the command; the hand does not slide (slip speed from the contact
    results); and it presses along the normal (true |f_t| / f_n far inside the mu = 1
    cone: the command has no tangential part). Fails if the force feedback or the hand
    task pushes sideways or lets the palm slide along the wall."""
    from drake_handmpc.experiments.humanoid_runs import CONTACT_SETTLE_S, summarize

    text = ("{reach: {start_s: 0.1, approach_s: 0.8, hold_s: 0.0}, "
            "simulation: {duration_s: 1.9}}")
    log = simulate(load_scenario(scenario_name="reach", scenario_text=text))
    summary = summarize(log)
    assert not summary["fell"] and summary["qp_failures"] == 0
    assert summary["hand_force_samples"] >= 10
    assert summary["hand_normal_force_error_max_ratio"] <= 0.10
    # Measured 0.008 (|f_t| / f_n of the true force); 0.05 is 3 degrees off the normal.
    assert summary["hand_tangential_over_normal_max"] < 0.05
    in_contact = log.hand_mode == 2
    onset = log.times_s[np.argmax(in_contact)]
    judged = in_contact & (log.times_s >= onset + CONTACT_SETTLE_S)
    assert judged.sum() >= 10 and log.hand_slip_speed.shape == log.times_s.shape
    # Measured over all 85 in-contact samples: median 2.4e-7 m/s, p90 2.8e-7, max 3.1e-3
    # (the landing). Sliding would be cm/s.
    slip = log.hand_slip_speed[judged]
    assert np.percentile(slip, 90) < 1e-4 and slip.max() < 5e-3, np.percentile(slip, [50, 100])


def test_stand_command_writes_its_outputs(tmp_path):
    from drake_handmpc.cli import main

    out = tmp_path / "stand"
    code = main(["stand", "--duration", "0.1", "--out", str(out), "--no-progress"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("fell", "com_tracking_rms_m", "footstep_error_max_m", "hand_force_rms_error_n",
                "qp_failures", "real_time_factor"):
        assert key in summary
    assert summary["fell"] is False
    for name in ("log.npz", "com_tracking.png", "footsteps.png"):
        assert (out / name).stat().st_size > 0


def _synthetic_log(count=101, dt=0.01):
    zeros = np.zeros((count, 3))
    return SimulationLog(
        scenario_name="synthetic", task="reach", times_s=np.arange(count) * dt,
        q=np.zeros((count, 38)), v=np.zeros((count, 37)), com=np.zeros((count, 6)),
        com_desired=np.zeros((count, 9)), hand_force_measured=zeros.copy(),
        hand_force_true=zeros.copy(), hand_force_desired=zeros.copy(),
        hand_mode=np.zeros(count), hand_target=zeros.copy(), palm_position=zeros.copy(),
        sole_positions=np.zeros((count, 2, 3)), actuation=np.zeros((count, 31)),
        fall_signals=np.tile([0.79, 0.0], (count, 1)), footstep=np.zeros((count, 8)),
        hand_normal=np.array([0.0, 1.0, 0.0]), sim_time_s=1.0, wall_time_s=2.0,
        real_time_factor=0.5, qp_solves=1000, qp_failures=0, gravity_fallbacks=0,
        mpc_failures=0, fell=False, fall_time_s=-1.0,
    )


def test_footstep_errors_by_hand():
    from drake_handmpc.experiments.humanoid_runs import footstep_errors

    log = _synthetic_log()
    t = log.times_s
    # Right foot planned to land at (0.1, -0.1) at 0.4 s; the plan moves to the next
    # (left) step at (0.2, 0.1), touchdown 0.9 s, once the first has landed.
    first = t < 0.4
    log.footstep[first] = [0.1, -0.1, 0.4, 0.0, 0.0, 0.0, 0.0, 0.1]
    log.footstep[~first] = [0.2, 0.1, 0.9, 1.0, 0.0, 0.0, 0.1, -0.1]
    # Actual: the right sole lands 3 mm short in x and 4 mm out in y (error 5 mm); the
    # left one lands exactly, but only after the log ends the plan is not judged.
    log.sole_positions[t >= 0.4, 1, :2] = [0.097, -0.104]
    log.sole_positions[t >= 0.9, 0, :2] = [0.2, 0.1]
    rows = footstep_errors(log)
    # Touchdown 0.9 s + 0.05 s settle = 0.95 s is inside the 1.0 s log: both judged.
    np.testing.assert_allclose(rows[:, 0], [0.4, 0.9])
    np.testing.assert_allclose(rows[:, 1], [0, 1])
    np.testing.assert_allclose(rows[:, 4], [0.005, 0.0], atol=1e-12)


def test_hand_force_metrics_by_hand():
    from drake_handmpc.experiments.humanoid_runs import hand_force_metrics

    log = _synthetic_log()
    t = log.times_s
    contact = t >= 0.2  # in contact from 0.2 s; judged from 0.5 s (0.3 s settle)
    log.hand_mode[contact] = 2
    log.hand_force_desired[contact] = [0.0, 30.0, 0.0]
    # Measured: 33 N normal (10 % over) and 3 N tangential along x.
    log.hand_force_measured[contact] = [3.0, 33.0, 0.0]
    log.hand_force_true[contact] = [3.0, 33.0, 0.0]
    metrics = hand_force_metrics(log)
    assert metrics["hand_force_samples"] == int(np.sum(t >= 0.5 - 1e-9))
    # |(3, 3, 0)| = sqrt(18) N in every judged sample.
    assert metrics["hand_force_rms_error_n"] == pytest.approx(np.sqrt(18.0))
    assert metrics["hand_normal_force_error_max_ratio"] == pytest.approx(0.1)
    assert metrics["hand_tangential_over_normal_max"] == pytest.approx(3.0 / 33.0)


@pytest.mark.parametrize("contact_model", ["point", "hydroelastic_with_fallback"])
def test_contact_materials_give_the_configured_friction(contact_model):
    from pydrake.geometry import Role

    text = ("{simulation: {ground_friction_mu: 0.8, "
            f"plant_config: {{contact_model: {contact_model}}}}}}}")
    scenario = load_scenario(scenario_name="reach", scenario_text=text)
    scenario.surfaces[0].friction_mu = 0.3  # the wall (a --set list would replace them all)
    _, handles = build_diagram(scenario)
    inspector = handles.scene_graph.model_inspector()
    mu = {}
    hydroelastic = {}
    for geometry_id in inspector.GetAllGeometryIds(Role.kProximity):
        properties = inspector.GetProximityProperties(geometry_id)
        name = inspector.GetName(geometry_id).split("::")[-1]
        mu[name] = properties.GetProperty("material", "coulomb_friction").static_friction()
        hydroelastic[name] = properties.HasGroup("hydroelastic")

    def combined(a, b):  # Drake's combination of two friction coefficients
        return 2 * a * b / (a + b)

    for side in ("left", "right"):
        assert combined(mu[f"{side}_hand_collision"], mu["wall_collision"]) == pytest.approx(0.3)
        assert combined(mu[f"{side}_foot_corner_0"], mu["ground"]) == pytest.approx(0.8)
        # Feet stay point contact (tiny corner spheres) under either model.
        assert not hydroelastic[f"{side}_foot_corner_0"]
        assert hydroelastic[f"{side}_hand_collision"] == (contact_model != "point")


def test_reach_compares_the_feedback_law_with_the_in_qp_hand_force(tmp_path):
    # Both hand-force modes on the same short reach (contact ramps up from ~1.6 s): the
    # comparison figure and per-mode summaries exist, and each mode tracked the force.
    from drake_handmpc.cli import main

    assert main(["reach", "--compare-modes", "--duration", "2.6", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    summaries = json.loads((tmp_path / "modes.json").read_text())
    assert set(summaries) == {"feedback", "in_qp"}
    for mode, summary in summaries.items():
        assert not summary["fell"], mode
        assert summary["hand_force_samples"] > 0, mode
        # 30 N commanded; 10 % is the tolerance for the reach-and-hold.
        assert summary["hand_normal_force_error_max_ratio"] < 0.10, mode
    assert (tmp_path / "hand_force_modes.png").stat().st_size > 10_000
