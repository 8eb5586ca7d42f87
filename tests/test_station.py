"""Stations, stacks and commanders: the named ports, a diagram of your own from the
pieces, the LIPM model read from the plant, and the scenario with one of everything on
both plants."""

import dataclasses

import numpy as np
import pytest

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.scenarios.scenario import load_scenario


def _port_names(system, kind):
    count = system.num_input_ports() if kind == "in" else system.num_output_ports()
    get = system.get_input_port if kind == "in" else system.get_output_port
    return {get(i).get_name() for i in range(count)}


def test_the_two_stations_export_the_shared_names():
    from drake_handmpc.running.reduced_loop import lipm_push_scenario
    from drake_handmpc.stations.station import HUMANOID_PORTS, REDUCED_PORTS, make_station

    scenario = load_scenario(scenario_name="default")
    plain = make_station(scenario).diagram
    handed = make_station(scenario, hand_interface=True).diagram
    assert _port_names(plain, "in") == {"actuation"}
    # The humanoid's hand interface is the palm and shoulder kinematics only (the hand
    # contact itself is the hand contact phase's, outside the station).
    hand_outputs = {"hand_position", "shoulder_position"}
    assert _port_names(handed, "in") == {"actuation"}
    assert _port_names(handed, "out") == _port_names(plain, "out") | hand_outputs
    assert (_port_names(handed, "in") | _port_names(handed, "out")) == set(HUMANOID_PORTS)

    # The reduced station of the same kind of scenario (plant: lipm), by the same call.
    reduced = make_station(lipm_push_scenario()).diagram
    reduced_names = _port_names(reduced, "in") | _port_names(reduced, "out")
    assert reduced_names <= set(REDUCED_PORTS)
    # What the walking stack reads has one name on both plants.
    shared = {"com_state", "hand_position", "shoulder_position"}
    assert shared <= reduced_names and shared <= set(HUMANOID_PORTS)
    # Each shared output means the same size on both.
    for name in shared:
        assert reduced.GetOutputPort(name).size() == handed.GetOutputPort(name).size(), name


@pytest.mark.parametrize("name", ["default", "lipm_push"])
def test_one_push_source_gives_the_scenarios_push_on_both_stations(name):
    # The same source on both stations: the push's force from its onset, zero from its
    # end on (half-open window), as exported on each station's push_force port.
    from drake_handmpc.core.config import PushConfig
    from drake_handmpc.stations.sources import PushForceSource
    from drake_handmpc.stations.station import make_station

    scenario = load_scenario(scenario_name=name)
    scenario.push = PushConfig(force_n=120.0, start_s=1.2, duration_s=0.3,
                               direction=[0.6, -0.8])
    station = make_station(scenario.validate())
    assert isinstance(station.diagram.GetSubsystemByName("push"), PushForceSource)
    context = station.diagram.CreateDefaultContext()
    port = station.diagram.GetOutputPort("push_force")
    expected = np.array([72.0, -96.0, 0.0])
    for time_s, force in ((0.0, 0.0), (1.1999, 0.0), (1.2, expected), (1.35, expected),
                          (1.4999, expected), (1.5, 0.0), (9.0, 0.0)):
        context.SetTime(time_s)
        np.testing.assert_allclose(port.Eval(context), force * np.ones(3), atol=1e-12,
                                   err_msg=f"{name} at {time_s} s")


def test_a_task_kind_without_a_commander_is_refused():
    from drake_handmpc.running.commanders import COMMANDERS, commander_for
    from drake_handmpc.scenarios.scenario import TASKS

    scenario = load_scenario(scenario_name="stand")
    # The schema's task names and the commanders are one list: each task has one.
    assert sorted(COMMANDERS) == sorted(TASKS) == ["demo", "reach", "stand", "walk"]
    scenario.task = "juggle"  # past validation, as a caller might set it
    with pytest.raises(ConfigError, match="task='juggle' has no commander"):
        commander_for(scenario)


def test_a_plant_key_outside_plant_config_is_an_unknown_field():
    with pytest.raises(ConfigError, match=r"unknown field simulation.contact_model "
                                          r"\(not in SimulationConfig\)"):
        load_scenario(scenario_name="stand",
                      scenario_text="{simulation: {contact_model: point}}")


def test_loggers_come_from_the_table_and_skip_missing_ports():
    from drake_handmpc.running.simulation import SIMULATION_LOG_TABLE, build_diagram

    stand = build_diagram(load_scenario(scenario_name="stand"))[1]
    demo = build_diagram(load_scenario(scenario_name="default"))[1]
    everything = {row.name for row in SIMULATION_LOG_TABLE}
    assert set(demo.loggers) == everything
    # Standing: no footstep plan and no hand command to log.
    assert set(stand.loggers) == everything - {"footstep", "hand_mode", "hand_force_desired",
                                               "hand_target", "chosen_contact",
                                               "contact_phase"}


def test_the_lipm_model_read_from_the_plant_matches_a_sum_over_bodies():
    from drake_handmpc.stations import humanoid
    from drake_handmpc.stations.station import make_humanoid_station

    station = make_humanoid_station(load_scenario(scenario_name="stand"))
    plant, instance = station.plant, station.humanoid
    model = humanoid.lipm_model(plant, station.scene_graph, instance, station.q0)
    # By hand: mass and first moment body by body, at the nominal stance.
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, station.q0)
    mass, moment = 0.0, np.zeros(3)
    for index in plant.GetBodyIndices(instance):
        body = plant.get_body(index)
        X_WB = body.EvalPoseInWorld(context)
        mass += body.default_mass()
        moment += body.default_mass() * X_WB.multiply(body.default_com())
    assert model.mass_kg == pytest.approx(mass, rel=1e-12)
    assert model.mass_kg == pytest.approx(humanoid.TOTAL_MASS_KG, rel=1e-9)
    assert model.com_height_m == pytest.approx(moment[2] / mass, abs=1e-12)
    # The feet the model was built with (models/make_humanoid.py).
    assert model.foot_length_m == pytest.approx(humanoid.FOOT_LENGTH_M, abs=1e-12)
    assert model.foot_width_m == pytest.approx(humanoid.FOOT_WIDTH_M, abs=1e-12)
    # The typed paper values are within 4 mm of the plant's CoM height.
    assert abs(model.com_height_m - humanoid.NOMINAL_COM_HEIGHT_M) < 0.004


def test_your_own_diagram_from_the_station_and_stacks_is_the_scenario_diagram():
    """The README example: the station, the controller and the walking stack by hand
    give the same walk as ``simulate`` on the scenario."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from drake_handmpc.running.simulation import simulate
    from drake_handmpc.running.stacks import (
        add_walking_stack,
        add_whole_body_controller,
        connect_reference,
        humanoid_walking_mpc,
    )
    from drake_handmpc.stations.station import make_humanoid_station

    scenario = load_scenario(scenario_name="walk_in_place",
                             scenario_text="{simulation: {duration_s: 0.3}}")
    station = make_humanoid_station(scenario)
    builder = DiagramBuilder()
    builder.AddSystem(station.diagram)
    controller = add_whole_body_controller(builder, station.diagram, station.plant,
                                           scenario.whole_body, station.q0,
                                           hand=scenario.hand.side,
                                           surface_boxes=scenario.environment().visual_boxes())
    mpc = humanoid_walking_mpc(scenario, station.plant, station.q0, station.humanoid)
    stack = add_walking_stack(builder, station.diagram, mpc, robot=scenario.robot,
                              mpc=scenario.mpc)
    connect_reference(builder, controller, stack.walking_mpc.GetOutputPort("com_desired"),
                      stack.walking_mpc.GetOutputPort("footstep_plan"))
    com_log = LogVectorOutput(station.diagram.GetOutputPort("com_state"), builder, 0.01)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(0.3)
    com = com_log.FindLog(simulator.get_context()).data().T

    log = simulate(scenario)
    assert com.shape == log.com.shape
    np.testing.assert_array_equal(com, log.com)


@pytest.mark.parametrize("plant", ["humanoid", "reduced"])
def test_one_of_everything_runs_on_both_plants(plant):
    scenario = load_scenario(scenario_name="one_of_everything",
                             scenario_text="{simulation: {duration_s: 0.3}}")
    if plant == "humanoid":
        from drake_handmpc.running.simulation import build_diagram, simulate

        log = simulate(scenario)
        assert log.error is None and not log.fell
        assert np.all(np.isfinite(log.q)) and np.all(np.isfinite(log.actuation))
        assert log.qp_failures == 0 and log.gravity_fallbacks == 0
        # The noisy, biased sensor reads force while the hand touches nothing.
        assert np.all(log.hand_force_true == 0.0)
        assert np.std(log.hand_force_measured[1:, 0]) > 0.5
        _, handles = build_diagram(scenario)
        assert handles.controller is not None and handles.hand_planner is not None
        names = {handles.scene_graph.model_inspector().GetName(g) for g in
                 handles.scene_graph.model_inspector().GetAllGeometryIds()}
        assert any(name.endswith("patch_rotated") for name in names)
        return
    from drake_handmpc.running.simulation import build_diagram, simulate

    reduced = dataclasses.replace(scenario, plant="lipm")
    log = simulate(reduced)
    assert log.plant == "lipm" and not log.fell and log.error is None
    assert len(log.plans) == 3  # the ticks at 0, 0.1, 0.2 s
    assert np.all(np.isfinite(log.com))
    _, handles = build_diagram(reduced)
    assert handles.hand_planner is not None
    # The reduced model is the plant's (robot_from_plant): its CoM height.
    assert handles.robot.com_height_m == pytest.approx(0.7837, abs=1e-4)
    np.testing.assert_allclose(log.com[:, 2], handles.robot.com_height_m)


@pytest.mark.parametrize("override, field", [
    ("{hand: {period_s: -0.01}}", "hand.period_s"),
    ("{hand: {rest_offset_m: [0.0, .nan, 0.0]}}", "hand.rest_offset_m"),
    ("{hand: {release_time_s: -1.0}}", "hand.release_time_s"),
])
def test_bad_hand_planner_settings_name_the_field(override, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_scenario(scenario_name="default", scenario_text=override)


def test_the_humanoid_walking_mpc_keeps_the_planned_com_off_the_wall():
    """The humanoid's Stage-1 MPC gets the wall's CoM keep-out rows, as the reduced
    model's does: from a CoM moving toward the wall (y = -0.15 m, -0.3 m/s, the wall's
    keep-out line at y = -0.4 m) the plan keeps every CoM sample
    ``body_keep_out_margin_m`` inside the line and buys it with a larger S; the same
    planner without the rows plans the CoM 2.1 cm past the margin."""
    from drake_handmpc.running.stacks import humanoid_walking_mpc
    from drake_handmpc.stations.station import make_humanoid_station
    from drake_handmpc.walking.lipm_mpc import WalkingMpc

    scenario = load_scenario(scenario_name="default")
    station = make_humanoid_station(scenario)
    mpc = humanoid_walking_mpc(scenario, station.plant, station.q0, station.humanoid).mpc
    environment = scenario.environment()
    (line,) = environment.body_half_planes()
    normal, offset = np.asarray(line.normal_xy), line.offset_m
    bare = WalkingMpc(robot=scenario.robot, gait=scenario.gait, mpc=scenario.mpc,
                      no_step_half_planes=environment.no_step_half_planes(),
                      initial_footholds=mpc.initial_footholds())
    state = np.array([[0.0, -0.15], [0.0, -0.3], [0.0, 0.0]])
    feet = mpc.initial_footholds()
    with_rows = mpc.solve(1.9, state, feet, 1)
    without = bare.solve(1.9, state, feet, 1)
    assert with_rows.status == without.status == "solved"
    margin = scenario.mpc.body_keep_out_margin_m

    def closest(plan):
        return float(np.min(plan.com_position[:, :2] @ normal - offset))

    assert closest(with_rows) >= margin - 1e-6
    assert closest(without) < margin - 0.01
    assert np.max(np.abs(with_rows.slack)) > np.max(np.abs(without.slack)) + 1e-3
