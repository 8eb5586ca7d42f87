"""LipmPlant: geometry helpers, Newton-Euler dynamics, the hand shift of eq. 3, footholds, falls."""

from __future__ import annotations

import math

import newton_euler  # tests/newton_euler.py
import numpy as np
import pytest
from pydrake.common.value import AbstractValue

from drake_handmpc.core.config import RobotConfig
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.core.lipm import GRAVITY, delta_zmp, zmp_hand
from drake_handmpc.stations.lipm_plant import (
    LipmPlant,
    convex_hull,
    distance_to_polygon,
    lipm_acceleration,
    project_to_polygon,
    support_polygon,
)
from drake_handmpc.walking.plan import Footstep, FootstepPlan

MASS, HEIGHT = 62.5, 0.78


# ------------------------------------------------------------------ geometry
def test_projection_matches_brute_force_nearest_point():
    """Nearest point of the hull of two feet vs a dense sampling of that hull."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        centers = rng.uniform(-0.3, 0.3, size=(2, 2))
        polygon = support_polygon(centers, 0.22, 0.12)
        # Dense samples of the hull: convex combinations of its vertices.
        weights = rng.dirichlet(np.ones(len(polygon)), size=20000)
        samples = np.vstack([weights @ polygon, polygon])
        edges = np.roll(polygon, -1, axis=0)
        for s in np.linspace(0, 1, 200):
            samples = np.vstack([samples, (1 - s) * polygon + s * edges])
        point = rng.uniform(-0.6, 0.6, size=2)
        projected = project_to_polygon(point, polygon)
        brute = samples[np.argmin(np.linalg.norm(samples - point, axis=1))]
        # Edge sampling at 1/200 of an edge (< 3 mm) bounds the brute-force error.
        assert np.linalg.norm(projected - point) <= np.linalg.norm(brute - point) + 1e-12
        assert np.linalg.norm(projected - point) >= np.linalg.norm(brute - point) - 3e-3
        assert distance_to_polygon(projected, polygon) == pytest.approx(0.0, abs=1e-12)


def test_convex_hull_area_of_two_feet():
    # Feet side by side at the same x: the hull is one 0.22 x (0.2 + 0.12) box.
    polygon = support_polygon([[0.0, 0.1], [0.0, -0.1]], 0.22, 0.12)
    x, y = polygon[:, 0], polygon[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(0.22 * 0.32, rel=1e-12)
    assert len(convex_hull(np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]]))) == 2


# ------------------------------------------------------------------ dynamics
def test_acceleration_inverts_eq3_and_matches_newton_euler_by_hand():
    rng = np.random.default_rng(11)
    for _ in range(50):
        c = np.array([*rng.uniform(-0.2, 0.2, 2), HEIGHT])
        cdd = rng.uniform(-2.0, 2.0, 2)
        p = np.array([*rng.uniform(-0.5, 0.5, 2), rng.uniform(0.5, 1.5)])
        f = rng.uniform(-60.0, 60.0, 3)
        z = zmp_hand(MASS, c, cdd, p, f)
        # With the eq. 3 CoP and no push the model returns the same acceleration.
        np.testing.assert_allclose(
            lipm_acceleration(MASS, HEIGHT, c[:2], z, p, f, np.zeros(3)), cdd, atol=1e-10)
        # Newton-Euler by hand for a push F at the CoM and no hand force:
        # m cdd = foot force + F, and the moment about the CoM vanishes with
        # vertical load m g - F_z at the CoP z: h f_feet_xy = (c - z)(m g - F_z).
        F = rng.uniform(-80.0, 80.0, 3)
        zmp = rng.uniform(-0.1, 0.1, 2)
        foot_xy = (c[:2] - zmp) * (MASS * GRAVITY - F[2]) / HEIGHT
        np.testing.assert_allclose(
            lipm_acceleration(MASS, HEIGHT, c[:2], zmp, p, np.zeros(3), F),
            (foot_xy + F[:2]) / MASS, atol=1e-10)


def plant_context(plant, com_desired, plan=None, hand_force=None, hand_point=None):
    context = plant.CreateDefaultContext()
    plant.get_com_desired_input_port().FixValue(context, np.asarray(com_desired, dtype=float))
    if plan is not None:
        plant.get_footstep_plan_input_port().FixValue(context, AbstractValue.Make(plan))
    if hand_force is not None:
        plant.get_hand_force_input_port().FixValue(context, np.asarray(hand_force, dtype=float))
        plant.get_hand_point_input_port().FixValue(context, np.asarray(hand_point, dtype=float))
    return context


def test_hand_force_shifts_the_zmp_by_eq7_and_keeps_the_commanded_acceleration():
    plant = LipmPlant()
    c = np.array([0.01, 0.02, HEIGHT])
    a_d = np.array([0.3, -0.2])
    desired = np.concatenate([c, np.zeros(3), [*a_d, 0.0]])
    p, f = np.array([0.4, 0.1, 1.1]), np.array([-40.0, 5.0, 15.0])
    context = plant_context(plant, desired, hand_force=f, hand_point=p)
    plant.set_com_state(context, c[:2])
    zmp_with = plant.get_zmp_output_port().Eval(context)
    free = plant_context(plant, desired)
    plant.set_com_state(free, c[:2])
    zmp_without = plant.get_zmp_output_port().Eval(free)
    np.testing.assert_allclose(zmp_with - zmp_without, delta_zmp(MASS, c, a_d, p, f), atol=1e-12)
    derivatives = plant.AllocateTimeDerivatives()
    plant.CalcTimeDerivatives(context, derivatives)
    # Unclamped (the CoP stays in the feet): the commanded acceleration is realized.
    np.testing.assert_allclose(derivatives.CopyToVector()[2:], a_d, atol=1e-10)


def test_cop_is_clamped_to_the_real_foot_and_the_acceleration_follows_it():
    plant = LipmPlant()
    # A 5 m/s^2 forward demand needs a CoP 0.4 m behind the CoM: outside both feet.
    desired = np.array([0.0, 0.0, HEIGHT, 0, 0, 0, 5.0, 0.0, 0.0])
    context = plant_context(plant, desired)
    zmp = plant.get_zmp_output_port().Eval(context)
    np.testing.assert_allclose(zmp, [-0.11, 0.0], atol=1e-12)  # the heel edge, x = -0.22 / 2
    derivatives = plant.AllocateTimeDerivatives()
    plant.CalcTimeDerivatives(context, derivatives)
    np.testing.assert_allclose(derivatives.CopyToVector()[2:],
                               [GRAVITY / HEIGHT * 0.11, 0.0], atol=1e-12)


def test_push_accelerates_the_com():
    plant = LipmPlant()
    desired = np.array([0.0, 0.0, HEIGHT, 0, 0, 0, 0, 0, 0])
    context = plant_context(plant, desired)
    plant.get_push_force_input_port().FixValue(context, [62.5, 0.0, 0.0])
    derivatives = plant.AllocateTimeDerivatives()
    plant.CalcTimeDerivatives(context, derivatives)
    # CoP at the CoM (0, 0) for zero demand, so only F / m = 1 m/s^2 remains.
    np.testing.assert_allclose(derivatives.CopyToVector()[2:], [1.0, 0.0], atol=1e-12)


# ------------------------------------------------------------ events, falls
def single_support_plan(time_s, stance_xy, swing_start_xy, double=False):
    return FootstepPlan(
        time_s=time_s, stance_side="left", stance_position_xy=np.asarray(stance_xy, float),
        swing_side="right", swing_start_xy=np.asarray(swing_start_xy, float),
        in_double_support=double,
        next_footstep=Footstep(np.array([0.2, -0.1]), "right", 1.0, 2.0),
        liftoff_time_s=1.0, touchdown_time_s=2.0, gait_phase=0.5,
    )


def test_footholds_switch_only_at_touchdown():
    plant = LipmPlant()
    desired = np.array([0.0, 0.0, HEIGHT, 0, 0, 0, 0, 0, 0])
    context = plant_context(plant, desired, single_support_plan(1.5, [0.0, 0.1], [0.0, -0.1]))
    state = plant.AllocateDiscreteVariables()
    plant.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)
    np.testing.assert_allclose(plant.get_foot_state_output_port().Eval(context),
                               [0.0, 0.1, 0.0, -0.1, 1.0, 0.0])
    # The plan moves the (airborne) right foot's start: nothing changes in the air.
    plant.get_footstep_plan_input_port().FixValue(
        context, AbstractValue.Make(single_support_plan(1.9, [0.0, 0.1], [0.5, 0.5])))
    plant.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)
    np.testing.assert_allclose(plant.get_foot_state_output_port().Eval(context)[2:4],
                               [0.0, -0.1])
    # Touchdown (double support): the right foot lands where the plan says and stays.
    plant.get_footstep_plan_input_port().FixValue(
        context, AbstractValue.Make(single_support_plan(2.0, [0.0, 0.1], [0.2, -0.1], True)))
    plant.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)
    plant.get_footstep_plan_input_port().FixValue(
        context, AbstractValue.Make(single_support_plan(2.05, [0.0, 0.1], [0.9, 0.9], True)))
    plant.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)
    np.testing.assert_allclose(plant.get_foot_state_output_port().Eval(context),
                               [0.0, 0.1, 0.2, -0.1, 1.0, 1.0])


def test_fall_flag_latches():
    plant = LipmPlant(fall_capture_margin_m=0.5)
    desired = np.array([0.0, 0.0, HEIGHT, 0, 0, 0, 0, 0, 0])
    context = plant_context(plant, desired)
    omega = math.sqrt(GRAVITY / HEIGHT)
    state = plant.AllocateDiscreteVariables()
    # Capture point 0.4 m beyond the toe (x = 0.11): not yet a fall.
    plant.set_com_state(context, [0.0, 0.0], [(0.11 + 0.4) * omega, 0.0])
    plant.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)
    assert plant.get_fallen_output_port().Eval(context)[0] == 0.0
    plant.set_com_state(context, [0.0, 0.0], [(0.11 + 0.6) * omega, 0.0])
    plant.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)
    assert plant.get_fallen_output_port().Eval(context)[0] == 1.0
    plant.set_com_state(context, [0.0, 0.0], [0.0, 0.0])
    plant.CalcForcedDiscreteVariableUpdate(context, state)
    context.SetDiscreteState(state)
    assert plant.get_fallen_output_port().Eval(context)[0] == 1.0


def test_non_finite_inputs_never_reach_the_state():
    plant = LipmPlant()
    context = plant_context(plant, np.full(9, np.nan),
                            hand_force=[np.nan, 0.0, 0.0], hand_point=[0.0, 0.0, 1.0])
    plant.get_push_force_input_port().FixValue(context, [np.inf, 0.0, 0.0])
    derivatives = plant.AllocateTimeDerivatives()
    plant.CalcTimeDerivatives(context, derivatives)
    assert np.all(np.isfinite(derivatives.CopyToVector()))


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"robot": RobotConfig(mass_kg=-1.0)}, "robot.mass_kg=-1.0"),
        ({"initial_footholds": [[0.0, np.nan], [0.0, -0.1]]}, "initial_footholds"),
        ({"initial_com_xy": [np.inf, 0.0]}, "initial_com_xy"),
        ({"kp": 0.0}, "kp=0.0"),
        ({"update_period_s": -0.01}, "update_period_s=-0.01"),
        ({"fall_capture_margin_m": float("nan")}, "fall_capture_margin_m=nan"),
    ],
)
def test_bad_plant_configuration_raises(kwargs, fragment):
    with pytest.raises(ConfigError) as error:
        LipmPlant(**kwargs)
    assert fragment in str(error.value)


def test_plant_derivatives_and_zmp_region_match_newton_euler_by_hand():
    """The plant's integrated acceleration against Newton-Euler written out in the test
    (tests/newton_euler.py: m a = m g + f_feet + f_hand + F, zero moment about the CoM),
    with the plant's own foot CoP (clamped or not), a hand force and a push; and
    lipm_zmp_region against c - h a / g of that Newton-Euler acceleration.

    Fails if any term of the plant's dynamics is wrong: a flipped p_z f_xy or p_xy f_z
    hand moment, a dropped push or hand vertical load, or a region map that disagrees."""
    from drake_handmpc.stations.lipm_plant import lipm_zmp_region

    plant = LipmPlant()
    rng = np.random.default_rng(5)
    clamped = 0
    for _ in range(20):
        com = rng.uniform(-0.1, 0.1, 2)
        velocity = rng.uniform(-0.3, 0.3, 2)
        point = np.array([*rng.uniform(-0.5, 0.5, 2), rng.uniform(0.5, 1.5)])
        force = rng.uniform(-60.0, 60.0, 3)
        push = rng.uniform(-80.0, 80.0, 3)
        # Near the state, so the PD terms stay small next to the 1.5 m/s^2 feed-forward.
        desired = np.concatenate([[*(com + rng.uniform(-3e-3, 3e-3, 2)), HEIGHT],
                                  [*(velocity + rng.uniform(-0.02, 0.02, 2)), 0.0],
                                  [*rng.uniform(-1.5, 1.5, 2), 0.0]])
        context = plant_context(plant, desired, hand_force=force, hand_point=point)
        plant.get_push_force_input_port().FixValue(context, push)
        plant.set_com_state(context, com, velocity)
        cop = plant.get_zmp_output_port().Eval(context)
        derivatives = plant.AllocateTimeDerivatives()
        plant.CalcTimeDerivatives(context, derivatives)
        xdot = derivatives.CopyToVector()
        c = np.array([*com, HEIGHT])
        expected = newton_euler.com_acceleration(MASS, c, cop, point, force, push)
        # One linear solve either way: round-off of O(10 m/s^2) accelerations.
        np.testing.assert_allclose(xdot[2:], expected, atol=1e-9)
        np.testing.assert_allclose(xdot[:2], velocity, atol=0.0)
        # The feet's CoP is the point whose moment balance gives that motion.
        np.testing.assert_allclose(
            newton_euler.foot_cop(MASS, c, expected, point, force, push), cop, atol=1e-9)
        # Up to 1.5 m/s^2 and 60 N need a CoP up to ~0.3 m away: some are clamped.
        needed = newton_euler.foot_cop(
            MASS, c, desired[6:8] + 100.0 * (desired[:2] - com) + 20.0 * (desired[3:5] - velocity),
            point, force, push=np.zeros(3))
        clamped += int(np.linalg.norm(needed - cop) > 1e-6)
        # The LIPM ZMP region: the CoP mapped to c - h a / g (no push), a = Newton-Euler.
        free = newton_euler.com_acceleration(MASS, c, cop, point, force)
        mapped = lipm_zmp_region(cop[None, :], MASS, point, force)[0]
        np.testing.assert_allclose(mapped, com - HEIGHT * free / GRAVITY, atol=1e-9)
    assert 3 <= clamped <= 17  # both branches of the CoP projection were exercised
    polygon = support_polygon([[0.0, 0.1]], 0.22, 0.12)
    np.testing.assert_allclose(lipm_zmp_region(polygon, MASS, [0, 0, 1], np.zeros(3)), polygon,
                               atol=1e-15)  # (m g Z) / (m g): rounding only


def test_body_half_plane_latches_a_body_contact_fall():
    from drake_handmpc.walking.plan import NoStepHalfPlane

    wall = NoStepHalfPlane((0.0, -1.0), -0.5)  # CoM at y <= 0.5 m
    plant = LipmPlant(body_half_planes=[wall])
    context = plant_context(plant, np.array([0.0, 0.0, HEIGHT, 0, 0, 0, 0, 0, 0]))
    update = plant.AllocateDiscreteVariables()
    # At rest above the left foot: inside the wall limit, no fall.
    plant.set_com_state(context, [0.0, 0.1])
    plant.CalcForcedDiscreteVariableUpdate(context, update)
    context.SetDiscreteState(update)
    assert plant.fall_reason(context) is None
    plant.set_com_state(context, [0.0, 0.51])
    plant.CalcForcedDiscreteVariableUpdate(context, update)
    context.SetDiscreteState(update)
    assert plant.fall_reason(context) == "body_contact"
    assert plant.get_fallen_output_port().Eval(context)[0] == 1.0
    with pytest.raises(ConfigError, match="body_half_planes"):
        LipmPlant(body_half_planes=[NoStepHalfPlane((0.0, -1.0), 0.5)])  # CoM 0 > -0.5


def test_cached_support_geometry_projects_as_the_array_reference():
    """SupportGeometry.project (floats, the derivative's path) equals project_to_polygon."""
    from drake_handmpc.stations.lipm_plant import SupportGeometry

    rng = np.random.default_rng(11)
    for _ in range(50):
        centers = rng.uniform(-0.3, 0.3, size=(int(rng.integers(1, 3)), 2))
        polygon = support_polygon(centers, 0.22, 0.12)
        geometry = SupportGeometry(polygon)
        for point in rng.uniform(-0.6, 0.6, size=(20, 2)):
            expected = project_to_polygon(point, polygon)
            # Same operations in the same order: equal to rounding (1e-15 m).
            assert np.allclose(geometry.project(*point), expected, atol=1e-15, rtol=0.0)


def test_derivative_matches_the_array_reference_after_touchdown():
    """The derivative (cached polygon) equals Newton-Euler with the rebuilt polygon, in
    double and single support, with hand and push forces on its inputs."""
    plant = LipmPlant()
    context = plant.CreateDefaultContext()
    plant.get_com_desired_input_port().FixValue(
        context, [0.03, 0.05, HEIGHT, 0.1, -0.2, 0.0, 0.4, -0.3, 0.0])
    push, hand_force, hand_point = [5.0, 60.0, 0.0], [-3.0, -40.0, 8.0], [0.1, 0.5, 1.1]
    plant.get_push_force_input_port().FixValue(context, push)
    plant.get_hand_force_input_port().FixValue(context, hand_force)
    plant.get_hand_point_input_port().FixValue(context, hand_point)
    single = Footstep(position_xy=np.array([0.2, 0.1]), side="left", liftoff_time_s=0.0,
                      touchdown_time_s=1.0)
    plans = [None, FootstepPlan(
        time_s=0.0, stance_side="right", stance_position_xy=np.array([0.0, -0.1]),
        swing_side="left", swing_start_xy=np.array([0.0, 0.1]), in_double_support=False,
        next_footstep=single, liftoff_time_s=0.0, touchdown_time_s=1.0, gait_phase=0.0)]
    for plan in plans:
        if plan is not None:
            plant.get_footstep_plan_input_port().FixValue(context, AbstractValue.Make(plan))
            context.SetDiscreteState(plant.EvalUniquePeriodicDiscreteUpdate(context).value())
        # Both feet (top edge at 0.1 + 0.06) or the right foot alone (-0.1 + 0.06), m.
        top = float(np.max(plant.support(context)[:, 1]))
        assert top == pytest.approx(0.16 if plan is None else -0.04, abs=1e-12)
        for com, velocity in (((0.0, 0.0), (0.0, 0.0)), ((0.05, 0.3), (0.2, 0.9))):
            plant.set_com_state(context, com, velocity)
            derivatives = plant.EvalTimeDerivatives(context).CopyToVector()
            desired = plant.get_com_desired_input_port().Eval(context)
            command = (desired[6:8] + 100.0 * (desired[0:2] - np.array(com))
                       + 20.0 * (desired[3:5] - np.array(velocity)))
            weight = MASS * GRAVITY
            needed = (weight * np.array(com) - MASS * HEIGHT * command
                      + hand_point[2] * np.array(hand_force[:2])
                      - np.array(hand_point[:2]) * hand_force[2]) / (weight - hand_force[2])
            zmp = project_to_polygon(needed, plant.support(context))
            expected = lipm_acceleration(MASS, HEIGHT, com, zmp, hand_point, hand_force, push)
            assert np.allclose(derivatives[:2], velocity, atol=0.0)
            assert np.allclose(derivatives[2:], expected, atol=1e-12, rtol=0.0)


def test_capture_point_fall_matches_the_hull_of_the_shifted_region():
    """The fall check's distance (the support polygon scaled and shifted by the hand force,
    without building the region) decides as the hull of lipm_zmp_region does."""
    from drake_handmpc.stations.lipm_plant import lipm_zmp_region

    rng = np.random.default_rng(23)
    omega = math.sqrt(GRAVITY / HEIGHT)
    polygon = support_polygon([[0.0, 0.1], [0.0, -0.1]], 0.22, 0.12)
    outcomes = []
    for _ in range(40):
        force = rng.uniform(-150.0, 150.0, 3)
        point = np.array([*rng.uniform(-0.6, 0.6, 2), rng.uniform(0.6, 1.4)])
        com = rng.uniform(-0.1, 0.1, 2)
        velocity = rng.uniform(-3.0, 3.0, 2)
        region = convex_hull(lipm_zmp_region(polygon, MASS, point, force))
        expected = distance_to_polygon(com + velocity / omega, region) > 0.5
        plant = LipmPlant(fall_capture_margin_m=0.5)
        context = plant_context(plant, np.zeros(9), hand_force=force, hand_point=point)
        plant.set_com_state(context, com, velocity)
        state = plant.AllocateDiscreteVariables()
        plant.CalcForcedDiscreteVariableUpdate(context, state)
        context.SetDiscreteState(state)
        assert (plant.fall_reason(context) == "capture_point") == expected
        outcomes.append(expected)
    assert 5 <= sum(outcomes) <= 35  # falls and no falls both checked
