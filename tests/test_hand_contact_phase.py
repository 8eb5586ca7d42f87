"""The hand contact phase: palm target, guarded approach, touch, force ramp, unloading."""

import math

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia

from drake_handmpc.core.contacts import ContactCandidate
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.hand.command import HandCommand, HandMode
from drake_handmpc.hand.config import ContactPhaseConfig
from drake_handmpc.hand.contact_phase import (
    FREE,
    HOLDING,
    RELEASED,
    UNLOADING,
    HandContactPhase,
)

RADIUS = 0.04
PRESS = 0.01
KP, KD = 400.0, 40.0
N = np.array([1.0, 0.0, 0.0])
SURFACE = np.array([0.5, 0.1, 0.9])
CANDIDATE = ContactCandidate.from_normal(SURFACE, N, 1.0, 400.0, "wall")


def _palm_plant():
    """One free body whose frame is the palm."""
    plant = MultibodyPlant(0.0)
    body = plant.AddRigidBody("palm", SpatialInertia.SolidSphereWithMass(1.0, RADIUS))
    plant.Finalize()
    return plant, body.body_frame()


def _phase(noise_std_n=0.0, **config):
    plant, frame = _palm_plant()
    system = HandContactPhase(plant, frame, RADIUS, ContactPhaseConfig(**config),
                              press_depth_m=PRESS, task_kp=KP, task_kd=KD, period_s=0.001,
                              sensor_noise_std_n=noise_std_n)
    return system, system.CreateDefaultContext(), plant


def _set(system, context, plant, *, t, mode, gap, force_n=0.0, v_n=0.0, planned=(0, 0, 0)):
    """Palm ``gap`` m off the surface moving at ``v_n`` m/s along n, sensor reading
    ``force_n`` N along n, planner in ``mode`` with force ``planned``."""
    context.SetTime(t)
    p = SURFACE + (RADIUS + gap) * N
    x = np.zeros(plant.num_positions() + plant.num_velocities())
    x[0] = 1.0  # identity quaternion
    x[4:7] = p
    x[7 + 3: 7 + 6] = v_n * N
    system.get_robot_state_input_port().FixValue(context, x)
    system.get_hand_force_measured_input_port().FixValue(context, force_n * N)
    system.get_hand_command_input_port().FixValue(context, HandCommand(
        mode=mode, target_W=SURFACE.copy(), candidate=CANDIDATE,
        force_desired_W=np.array(planned, dtype=float), candidate_index=0))


def _tick(system, context):
    context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))


def _phase_of(system, context):
    return int(system.GetOutputPort("contact_phase").Eval(context)[0])


def test_palm_target_lies_one_radius_minus_press_out_of_the_surface():
    system, context, plant = _phase(guard_distance_m=0.0)
    _set(system, context, plant, t=0.0, mode=HandMode.REACHING, gap=0.2)
    command = system.get_palm_command_output_port().Eval(context)
    assert command.mode == HandMode.REACHING
    np.testing.assert_allclose(command.target_W, [0.5 + 0.03, 0.1, 0.9], atol=1e-12)
    np.testing.assert_array_equal(command.force_desired_W, np.zeros(3))


def test_guard_servoes_the_normal_speed_near_the_surface_and_not_far_from_it():
    system, context, plant = _phase(guard_distance_m=0.03, impact_velocity_mps=0.05,
                                    guard_deceleration_mps2=1.0, guard_velocity_gain=80.0)
    goal = SURFACE + (RADIUS - PRESS) * N
    # Far: the goal itself.
    _set(system, context, plant, t=0.0, mode=HandMode.REACHING, gap=0.1, v_n=-0.5)
    np.testing.assert_allclose(system.get_palm_command_output_port().Eval(context).target_W,
                               goal, atol=1e-12)
    # Near and fast: the PD acceleration the target implies is the speed servo's.
    gap, v_n = 0.01, -0.4
    _set(system, context, plant, t=0.0, mode=HandMode.REACHING, gap=gap, v_n=v_n)
    target = system.get_palm_command_output_port().Eval(context).target_W
    palm = SURFACE + (RADIUS + gap) * N
    a_n = KP * float(N @ (target - palm)) - KD * v_n
    v_allow = math.sqrt(0.05 ** 2 + 2.0 * 1.0 * gap)
    assert a_n == pytest.approx(-80.0 * (v_n + v_allow), rel=1e-9)
    assert a_n > KP * float(N @ (goal - palm)) - KD * v_n  # brakes harder than the PD
    # Near but already slow: the PD toward the goal is gentler, the goal stays.
    _set(system, context, plant, t=0.0, mode=HandMode.REACHING, gap=gap, v_n=0.0)
    np.testing.assert_allclose(system.get_palm_command_output_port().Eval(context).target_W,
                               goal, atol=1e-12)


def test_a_force_with_no_chosen_surface_is_no_touch():
    system, context, plant = _phase(touch_force_n=2.0, filter_time_constant_s=0.0)
    _set(system, context, plant, t=0.100, mode=HandMode.REACHING, gap=0.0, force_n=5.0)
    # The same force at the surface, but the command holds no candidate (a bump, or a
    # bias that would otherwise fake a touch at the next choice).
    command = system.get_hand_command_input_port().Eval(context)
    system.get_hand_command_input_port().FixValue(context, HandCommand(
        mode=HandMode.REACHING, target_W=command.target_W))
    _tick(system, context)
    assert _phase_of(system, context) == FREE
    # With the candidate chosen, it is.
    _set(system, context, plant, t=0.101, mode=HandMode.REACHING, gap=0.0, force_n=5.0)
    _tick(system, context)
    assert _phase_of(system, context) == HOLDING


def test_touch_needs_force_at_the_surface_then_ramps_from_touch_force_to_the_plan():
    system, context, plant = _phase(touch_force_n=2.0, force_ramp_s=0.04, hold_force_n=0.0,
                                    filter_time_constant_s=0.0)
    # A biased sensor far from the surface is no touch.
    _set(system, context, plant, t=0.100, mode=HandMode.REACHING, gap=0.1, force_n=5.0)
    _tick(system, context)
    assert _phase_of(system, context) == FREE
    assert system.get_hand_contact_output_port().Eval(context)[0] == 0.0
    # At the surface: the touch, at once.
    _set(system, context, plant, t=0.101, mode=HandMode.REACHING, gap=0.0, force_n=5.0)
    _tick(system, context)
    assert _phase_of(system, context) == HOLDING
    assert system.get_hand_contact_output_port().Eval(context)[0] == 1.0
    command = system.get_palm_command_output_port().Eval(context)
    assert command.mode == HandMode.IN_CONTACT
    np.testing.assert_allclose(command.force_desired_W, 5.0 * N, atol=1e-12)
    # The planner's plan arrives: half way through the ramp the minimum-jerk blend is 1/2.
    plan = np.array([45.0, 10.0, 20.0])
    _set(system, context, plant, t=0.121, mode=HandMode.IN_CONTACT, gap=0.0, force_n=5.0,
         planned=plan)
    command = system.get_palm_command_output_port().Eval(context)
    np.testing.assert_allclose(command.force_desired_W, 0.5 * (5.0 * N + plan), atol=1e-9)
    _set(system, context, plant, t=0.2, mode=HandMode.IN_CONTACT, gap=0.0, force_n=5.0,
         planned=plan)
    np.testing.assert_allclose(system.get_palm_command_output_port().Eval(context)
                               .force_desired_W, plan, atol=1e-12)


def test_preload_keeps_a_small_normal_force_while_holding():
    system, context, plant = _phase(hold_force_n=3.0, force_ramp_s=0.0, filter_time_constant_s=0.0)
    _set(system, context, plant, t=0.1, mode=HandMode.REACHING, gap=0.0, force_n=4.0)
    _tick(system, context)
    _set(system, context, plant, t=0.2, mode=HandMode.IN_CONTACT, gap=0.0, force_n=4.0,
         planned=(0.5, 2.0, 0.0))
    force = system.get_palm_command_output_port().Eval(context).force_desired_W
    np.testing.assert_allclose(force, [3.0, 2.0, 0.0], atol=1e-12)


def test_release_unloads_then_leaves_and_ignores_a_later_touch():
    system, context, plant = _phase(force_ramp_s=0.0, unload_s=0.1, hold_force_n=0.0,
                                    touch_force_n=2.0, filter_time_constant_s=0.0)
    plan = 40.0 * N
    _set(system, context, plant, t=0.1, mode=HandMode.REACHING, gap=0.0, force_n=4.0)
    _tick(system, context)
    _set(system, context, plant, t=0.2, mode=HandMode.IN_CONTACT, gap=0.0, force_n=40.0,
         planned=plan)
    _tick(system, context)
    _set(system, context, plant, t=0.3, mode=HandMode.RELEASING, gap=0.0, force_n=40.0)
    _tick(system, context)
    assert _phase_of(system, context) == UNLOADING
    assert system.get_hand_contact_output_port().Eval(context)[0] == 0.0
    forces = []
    for k in range(1, 101):
        _set(system, context, plant, t=0.3 + 0.001 * k, mode=HandMode.RELEASING, gap=0.0,
             force_n=20.0)
        command = system.get_palm_command_output_port().Eval(context)
        forces.append(float(N @ command.force_desired_W))
        _tick(system, context)
        if _phase_of(system, context) == RELEASED:
            break
    assert forces[0] < 40.0 and np.all(np.diff(forces) <= 1e-12)  # a monotone unload
    assert _phase_of(system, context) == RELEASED
    # It ended once the command fell below the touch force, before the ramp's end.
    assert 0.0 <= forces[-1] < 2.0 + 1e-9 and len(forces) < 100
    command = system.get_palm_command_output_port().Eval(context)
    assert command.mode == HandMode.RELEASING
    np.testing.assert_array_equal(command.force_desired_W, np.zeros(3))
    # A force at the surface during the release is not a new touch.
    _set(system, context, plant, t=0.5, mode=HandMode.RELEASING, gap=0.0, force_n=30.0)
    _tick(system, context)
    assert _phase_of(system, context) == RELEASED


def _command(system, context, mode, target):
    system.get_hand_command_input_port().FixValue(context, HandCommand(
        mode=mode, target_W=np.array(target, dtype=float), candidate=CANDIDATE,
        force_desired_W=np.zeros(3), candidate_index=0))


def _released(retract_s, rest, **config):
    """A phase that touched at 0.1 s and was released from 0.2 s, ticked at 1 ms until
    RELEASED; returns (system, context, the time RELEASED began)."""
    system, context, plant = _phase(force_ramp_s=0.0, unload_s=0.01, hold_force_n=0.0,
                                    touch_force_n=2.0, filter_time_constant_s=0.0,
                                    retract_s=retract_s, **config)
    _set(system, context, plant, t=0.1, mode=HandMode.REACHING, gap=0.0, force_n=4.0)
    _tick(system, context)
    assert _phase_of(system, context) == HOLDING
    t = 0.2
    _set(system, context, plant, t=t, mode=HandMode.RELEASING, gap=0.0, force_n=4.0)
    _command(system, context, HandMode.RELEASING, rest)
    while _phase_of(system, context) != RELEASED:
        t += 0.001
        context.SetTime(t)
        _tick(system, context)
    return system, context, t


def test_the_palm_retracts_to_the_rest_point_along_a_minimum_jerk_path():
    """After unloading the target moves from ``retract_lift_m`` off the surface at the palm
    to the rest point in ``retract_s`` (10 s^3 - 15 s^4 + 6 s^5 of the way at s = elapsed /
    retract_s), stays RELEASING while the planner is already idle, then passes the
    planner's command on; a target that jumped there swung the humanoid's arm hard enough
    to cost its CoM 0.055 m/s toward the wall and call the hand again (measured on the
    low-friction case)."""
    rest = np.array([0.2, -0.3, 0.6])
    system, context, released_at = _released(0.4, rest, retract_lift_m=0.02)
    # The palm's centre at the surface (gap 0) when unloading ends, lifted 2 cm along n.
    held = SURFACE + (RADIUS + 0.02) * N
    rest_goal = rest + (RADIUS - PRESS) * N  # the target the planner's rest point gives
    for elapsed in (0.0, 0.1, 0.2, 0.3, 0.399):
        context.SetTime(released_at + elapsed)
        # The planner is idle from 0.15 s on: the retraction goes on regardless.
        _command(system, context, HandMode.IDLE if elapsed > 0.15 else HandMode.RELEASING,
                 rest)
        command = system.get_palm_command_output_port().Eval(context)
        s = elapsed / 0.4
        blend = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        assert command.mode == HandMode.RELEASING
        np.testing.assert_allclose(command.target_W, held + blend * (rest_goal - held),
                                   atol=1e-12)
        np.testing.assert_array_equal(command.force_desired_W, np.zeros(3))
    context.SetTime(released_at + 0.4)
    assert system.get_palm_command_output_port().Eval(context).mode == HandMode.IDLE
    # A new reach interrupts a retraction at once.
    context.SetTime(released_at + 0.2)
    _command(system, context, HandMode.REACHING, SURFACE)
    command = system.get_palm_command_output_port().Eval(context)
    assert command.mode == HandMode.REACHING
    np.testing.assert_allclose(command.target_W, SURFACE + (RADIUS - PRESS) * N, atol=1e-12)


def test_without_a_retraction_time_the_target_jumps_to_the_rest_point():
    rest = np.array([0.2, -0.3, 0.6])
    system, context, _ = _released(0.0, rest)
    command = system.get_palm_command_output_port().Eval(context)
    assert command.mode == HandMode.RELEASING
    np.testing.assert_allclose(command.target_W, rest + (RADIUS - PRESS) * N, atol=1e-12)
    _command(system, context, HandMode.IDLE, rest)
    assert system.get_palm_command_output_port().Eval(context).mode == HandMode.IDLE


def test_filter_is_a_first_order_low_pass_with_the_stated_time_constant():
    tau = 0.005
    system, context, plant = _phase(filter_time_constant_s=tau)
    _set(system, context, plant, t=0.0, mode=HandMode.IDLE, gap=0.2, force_n=10.0)
    for _ in range(5):
        _tick(system, context)
    filtered = system.get_hand_force_filtered_output_port().Eval(context)
    # Step response of the exact discretization after 5 ticks of 1 ms.
    assert filtered[0] == pytest.approx(10.0 * (1.0 - math.exp(-0.005 / tau)), rel=1e-12)


def test_noisy_sensor_in_free_air_at_the_surface_is_no_touch():
    """Seeded noise of 10 N per axis at the surface with no contact: the noise-aware
    threshold never reads a touch; the plain 2 N threshold does."""
    rng = np.random.default_rng(3)
    noise = 10.0 * rng.standard_normal((2000, 3))
    touched = {}
    for noise_std_n in (10.0, 0.0):
        system, context, plant = _phase(noise_std_n=noise_std_n, touch_force_n=2.0)
        touched[noise_std_n] = False
        for k in range(noise.shape[0]):
            _set(system, context, plant, t=0.001 * k, mode=HandMode.REACHING, gap=0.0)
            system.get_hand_force_measured_input_port().FixValue(context, noise[k])
            _tick(system, context)
            if _phase_of(system, context) != FREE:
                touched[noise_std_n] = True
                break
    assert touched == {10.0: False, 0.0: True}
    # The threshold: 3 sigma of the 5 ms filter's output for white noise redrawn at 1 kHz.
    system, _, _ = _phase(noise_std_n=10.0)
    a = 1.0 - math.exp(-0.001 / 0.005)
    assert system.touch_force_n == pytest.approx(3.0 * 10.0 * math.sqrt(a / (2.0 - a)))


def test_feedback_filter_follows_the_noise_level_and_delays_command_and_measurement_alike():
    # Noiseless sensor: the feedback is the sensor as it is.
    system, context, plant = _phase(noise_std_n=0.0)
    _set(system, context, plant, t=0.0, mode=HandMode.REACHING, gap=0.1, force_n=7.0)
    _tick(system, context)
    np.testing.assert_array_equal(
        system.get_hand_force_feedback_output_port().Eval(context), 7.0 * N)
    # 10 N noise: time constant 0.001 s/N * 10 N = 10 ms; with no command the feedback
    # is the measured force's step response 1 - exp(-t / tau).
    system, context, plant = _phase(noise_std_n=10.0, feedback_filter_s_per_n=0.001)
    assert system.feedback_filter_time_constant_s == pytest.approx(0.01)
    _set(system, context, plant, t=0.0, mode=HandMode.REACHING, gap=0.1, force_n=10.0)
    for _ in range(7):
        _tick(system, context)
    assert system.get_hand_force_feedback_output_port().Eval(context)[0] == pytest.approx(
        10.0 * (1.0 - math.exp(-0.007 / 0.01)), rel=1e-12)
    # Holding through the force ramp with the sensor reading exactly the command: once
    # the touch's own transient has decayed (5 time constants), the error the feedback
    # sees (command - feedback) is ~0 although the filtered measurement alone lags the
    # ramp by newtons.
    system, context, plant = _phase(noise_std_n=10.0, filter_time_constant_s=0.0,
                                    touch_force_n=2.0, hold_force_n=0.0, force_ramp_s=0.1)
    plan = np.array([80.0, 0.0, 0.0])
    _set(system, context, plant, t=0.0, mode=HandMode.REACHING, gap=0.0, force_n=40.0)
    _tick(system, context)
    assert _phase_of(system, context) == HOLDING
    errors, lags = [], []
    filtered_measured = 1.0 - math.exp(-0.001 / 0.01)  # per N: the touch tick's 40 N
    filtered_measured *= 40.0
    a = 1.0 - math.exp(-0.001 / 0.01)
    for k in range(1, 100):
        _set(system, context, plant, t=0.001 * k, mode=HandMode.IN_CONTACT, gap=0.0,
             planned=plan)
        command = np.array(system.get_palm_command_output_port().Eval(context).force_desired_W)
        system.get_hand_force_measured_input_port().FixValue(context, command)
        _tick(system, context)
        filtered_measured += a * (command[0] - filtered_measured)
        command = np.array(system.get_palm_command_output_port().Eval(context).force_desired_W)
        system.get_hand_force_measured_input_port().FixValue(context, command)
        feedback = system.get_hand_force_feedback_output_port().Eval(context)
        if k >= 50:
            errors.append(abs(command[0] - feedback[0]))
            lags.append(command[0] - filtered_measured)
    assert max(errors) < 0.05
    assert max(lags) > 5.0


def test_config_rejects_bad_values():
    with pytest.raises(ConfigError, match="impact_velocity_mps"):
        ContactPhaseConfig(impact_velocity_mps=0.0).validate()
    from drake_handmpc.contact_planner import ContactPlannerConfig

    with pytest.raises(ConfigError, match="contact_planner.contact_friction_margin"):
        ContactPlannerConfig(contact_friction_margin=1.5).validate()
    plant, frame = _palm_plant()
    with pytest.raises(ConfigError, match="press_depth_m"):
        HandContactPhase(plant, frame, RADIUS, press_depth_m=RADIUS)
