"""The reduced loop's integration of LipmPlant against closed-form LIPM solutions.

The plant alone, simulated with the integrator of the reduced closed loop
(``reduced_loop.configure_integrator``), on two inputs whose CoM motion is known in closed form:

* a demand the feet cannot give in either axis: the centre of pressure sits on a corner
  Z of the support polygon and ``c(t) = Z + (c0 - Z) cosh(omega t)`` (the LIPM on a fixed
  ZMP);
* a forward demand the feet cannot give plus a sideways push step: the centre of pressure
  slides along the heel edge, so x follows the cosh of the heel line, and y, unclamped,
  follows the PD's critically damped response to the push,
  ``y(t) = a0 / lambda^2 (1 - (1 + lambda tau) exp(-lambda tau))`` (a0 = F / m,
  lambda = sqrt(kp) = kd / 2, tau the time since the step).

Both must hold to 1e-6 m, the accuracy the reduced loop's results are quoted to; the
loop's former target accuracy 1e-5 missed it on the corner case (2.3e-6 m measured).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_handmpc.core.config import RobotConfig
from drake_handmpc.core.lipm import GRAVITY
from drake_handmpc.running import reduced_loop
from drake_handmpc.stations.lipm_plant import LipmPlant

ROBOT = RobotConfig()
OMEGA = math.sqrt(GRAVITY / ROBOT.com_height_m)
HEEL_X = -0.5 * ROBOT.foot_length_m  # both feet at x = 0, y = +-0.1 (the plant's default)
OUTER_Y = -0.1 - 0.5 * ROBOT.foot_width_m


def simulate(desired_acceleration_xy, push=None, times=()):
    """(len(times), 4) CoM state of the plant tracking a fixed CoM at the origin with the
    given feed-forward acceleration (m/s^2), under ``push`` (a trajectory, N) or none."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(LipmPlant(robot=ROBOT))
    desired = np.zeros(9)
    desired[2] = ROBOT.com_height_m
    desired[6:8] = desired_acceleration_xy
    source = builder.AddSystem(ConstantVectorSource(desired))
    builder.Connect(source.get_output_port(), plant.get_com_desired_input_port())
    if push is not None:
        push_source = builder.AddSystem(TrajectorySource(push))
        builder.Connect(push_source.get_output_port(), plant.get_push_force_input_port())
    simulator = Simulator(builder.Build())
    reduced_loop.configure_integrator(simulator)
    context = plant.GetMyContextFromRoot(simulator.get_mutable_context())
    simulator.Initialize()
    states = []
    for time_s in times:
        simulator.AdvanceTo(time_s)
        states.append(context.get_continuous_state_vector().CopyToVector())
    return np.array(states)


def test_cop_on_a_corner_gives_the_cosh_of_the_lipm():
    times = np.linspace(0.05, 0.6, 12)
    states = simulate([1000.0, 1000.0], times=times)
    corner = np.array([HEEL_X, OUTER_Y])
    expected = corner - corner * np.cosh(OMEGA * times)[:, None]
    np.testing.assert_allclose(states[:, :2], expected, atol=1e-6, rtol=0.0)
    np.testing.assert_allclose(states[:, 2:], -corner * OMEGA * np.sinh(OMEGA * times)[:, None],
                               atol=1e-5, rtol=0.0)


def test_cop_on_an_edge_gives_the_cosh_and_the_pd_response_to_a_push():
    force_n, onset_s = 30.0, 0.1003  # off the plant's 10 ms update grid
    push = PiecewisePolynomial.ZeroOrderHold(
        [0.0, onset_s, 5.0], np.array([[0.0, 0.0, 0.0], [0.0, force_n, 0.0],
                                       [0.0, force_n, 0.0]]).T)
    times = np.linspace(0.05, 0.6, 12)
    states = simulate([1000.0, 0.0], push, times)
    np.testing.assert_allclose(states[:, 0], HEEL_X - HEEL_X * np.cosh(OMEGA * times),
                               atol=1e-6, rtol=0.0)
    rate = math.sqrt(100.0)  # the plant's default kp = 100 1/s^2, kd = 20 1/s = 2 rate
    tau = np.maximum(times - onset_s, 0.0)
    expected_y = (force_n / ROBOT.mass_kg / rate**2
                  * (1.0 - (1.0 + rate * tau) * np.exp(-rate * tau)))
    np.testing.assert_allclose(states[:, 1], expected_y, atol=1e-6, rtol=0.0)
    assert states[-1, 1] == pytest.approx(force_n / ROBOT.mass_kg / rate**2, rel=0.05)
