"""A user's own diagram with the package's systems stops at a fall, like the package's runs.

The diagram is the README's second snippet (``WalkingMpcSystem`` driving ``LipmPlant``)
with a push on the plant's ``push_force`` input. Without a monitor the fallen point mass
is integrated on (a 160 N push to -y for 0.1 s at 1 s: the CoM at y = -999,458 m after
6 s, measured); ``drake_handmpc.stop_at_fall`` stops it ``FALL_STOP_MARGIN_S`` after
the fall.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

import drake_handmpc as dh

PUSH_N = 160.0  # to -y, from 1.0 s for 0.1 s


def _own_diagram():
    robot, gait, mpc = dh.RobotConfig(), dh.GaitConfig(), dh.MpcConfig()
    builder = DiagramBuilder()
    walking_mpc = builder.AddSystem(dh.WalkingMpcSystem.from_config(
        robot=robot, gait=gait, mpc=mpc, reference_velocity_xy=(0.2, 0.0)))
    feet = walking_mpc.mpc.initial_footholds()
    plant = builder.AddSystem(dh.LipmPlant(
        robot=robot, initial_footholds=np.vstack([feet.left_xy, feet.right_xy]),
        initial_com_xy=0.5 * (feet.left_xy + feet.right_xy),
        update_period_s=mpc.period_s / 10))
    builder.Connect(plant.get_com_state_output_port(), walking_mpc.get_com_state_input_port())
    builder.Connect(walking_mpc.get_com_desired_output_port(),
                    plant.get_com_desired_input_port())
    builder.Connect(walking_mpc.get_footstep_plan_output_port(),
                    plant.get_footstep_plan_input_port())
    no_hand = builder.AddSystem(ConstantVectorSource([float(mpc.horizon_steps)]))
    builder.Connect(no_hand.get_output_port(), walking_mpc.get_reach_delay_steps_input_port())
    push = PiecewisePolynomial.ZeroOrderHold([0.0, 1.0, 1.1, 10.0], np.array(
        [[0.0, 0.0, 0.0], [0.0, -PUSH_N, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]).T)
    source = builder.AddSystem(TrajectorySource(push))
    builder.Connect(source.get_output_port(), plant.get_push_force_input_port())
    com_log = LogVectorOutput(plant.get_com_state_output_port(), builder, 0.01)
    return builder.Build(), plant, com_log


def test_a_users_diagram_stops_at_the_lipm_plants_fall():
    diagram, plant, com_log = _own_diagram()
    simulator = Simulator(diagram)
    monitor = dh.stop_at_fall(simulator, plant)
    simulator.AdvanceTo(6.0)
    root = simulator.get_context()
    assert monitor.stopped and monitor.fall_time_s is not None
    assert 1.0 < monitor.fall_time_s < 3.0  # after the push, long before 6 s
    # Stopped FALL_STOP_MARGIN_S (0.2 s) after the fall, within one 10 ms plant update.
    assert root.get_time() == pytest.approx(monitor.fall_time_s + dh.FALL_STOP_MARGIN_S,
                                            abs=0.011)
    assert plant.get_fallen_output_port().Eval(plant.GetMyContextFromRoot(root))[0] == 1.0
    y = com_log.FindLog(root).data()[1]
    assert np.min(y) > -1.0  # m: where the fall left it, not kilometres on


def test_stop_at_fall_refuses_a_system_without_a_fall_output():
    diagram, _, _ = _own_diagram()
    source = ConstantVectorSource([0.0])
    with pytest.raises(dh.ConfigError, match="fall_signals"):
        dh.stop_at_fall(Simulator(source), source)
    with pytest.raises(dh.ConfigError, match="margin_s"):
        dh.stop_at_fall(Simulator(diagram), diagram, margin_s=-1.0)


def test_stop_at_fall_reads_the_humanoid_stations_fall_signals():
    """On the humanoid station the monitor judges ``fall_signals`` with the package's fall
    definition: a standing robot is not stopped, and the same monitor on a pelvis height
    below 0.55 m (the criterion of ``drake_handmpc.stations.falls``) reports the fall."""
    from drake_handmpc.scenarios.scenario import load_scenario
    from drake_handmpc.stations.falls import FallCriterion
    from drake_handmpc.stations.station import make_humanoid_station

    station = make_humanoid_station(load_scenario(scenario_name="stand"))
    builder = DiagramBuilder()
    builder.AddSystem(station.diagram)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant_context = station.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    station.plant.SetPositions(plant_context, station.q0)
    monitor = dh.stop_at_fall(simulator, station.diagram)
    simulator.AdvanceTo(0.01)  # s: the robot (unactuated) has not dropped 0.23 m yet
    assert not monitor.stopped and monitor.fall_time_s is None
    low = station.q0.copy()
    low[6] = FallCriterion().pelvis_min_height_m - 0.05  # pelvis z, m (q = [quat, xyz, ...])
    station.plant.SetPositions(plant_context, low)
    simulator.AdvanceTo(0.02)
    assert monitor.fall_time_s is not None
