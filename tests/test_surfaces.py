"""Typed surfaces: each kind's geometry sits where its candidates say, its half-planes
follow its face, the YAML list loads and dumps, and a kind added in one file
(``tests/handrail_surface.py``) reaches both the plant and the contact planner."""

import math

import handrail_surface  # noqa: F401  (registers the kind "handrail")
import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from drake_handmpc.core.errors import ConfigError
from drake_handmpc.environment import BoxConfig, Environment, PanelConfig, surface_kinds
from drake_handmpc.running.simulation import build_diagram
from drake_handmpc.scenarios.scenario import load_scenario
from drake_handmpc.stations.station import add_scenario_plant

# The shipped demo's wall (on the robot's right, facing +y) with two of its candidates,
# and one more entry: a handrail on the robot's left (its normal -y, toward the robot).
WALL = ("{kind: wall, position_m: [0.0, -0.65], candidates: ["
        "{name: mid, position_m: [0.0, 0.0, 1.1], max_normal_force_n: 400.0}, "
        "{name: low, position_m: [0.0, 0.0, 0.9], max_normal_force_n: 400.0}]}")
RAIL = ("{kind: handrail, position_m: [0.0, 0.55, 1.05], yaw_rad: -1.5707963267948966, "
        "friction_mu: 0.7, candidates: [{name: rail_back, along_m: 0.2, mu: 0.7}, "
        "{name: rail_front, along_m: -0.2, mu: 0.7}]}")


def _query(scenario):
    builder = DiagramBuilder()
    plant, scene_graph, _, _ = add_scenario_plant(builder, scenario)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    return query, query.inspector()


def _geometry(inspector, suffix):
    (found,) = [g for g in inspector.GetAllGeometryIds()
                if inspector.GetName(g).endswith(suffix)]
    return found


def _distances_along_normals(scenario, geometry_suffix, names):
    """Signed distance from the named geometry to each candidate point and to the point
    5 cm out along the candidate's normal, in m."""
    query, inspector = _query(scenario)
    geometry = _geometry(inspector, geometry_suffix)
    result = []
    for candidate in scenario.contact_candidates():
        if candidate.name not in names:
            continue
        for offset in (0.0, 0.05):
            point = candidate.position + offset * candidate.normal
            distance = {d.id_G: d.distance for d in query.ComputeSignedDistanceToPoint(point)}
            result.append((offset, distance[geometry]))
    return result


def test_a_surface_kind_added_in_one_file_reaches_the_plant_and_the_planner():
    from pydrake.geometry import Role
    from pydrake.multibody.plant import CalcContactFrictionFromSurfaceProperties

    from drake_handmpc.contact_planner import plan_contact
    from drake_handmpc.core.lipm import delta_zmp

    assert "handrail" in surface_kinds()
    scenario = load_scenario(None, "default", f"{{surfaces: [{WALL}, {RAIL}]}}")
    rail_names = {"rail_back", "rail_front"}
    # The plant: the bar is in the scene, its surface through each candidate point (a
    # 2 cm cylinder, so 5 cm out along the normal is 5 cm away).
    for offset, distance in _distances_along_normals(scenario, "handrail_collision",
                                                     rail_names):
        assert distance == pytest.approx(offset, abs=1e-9)
    # The hand against the rail combines to the rail's 0.7 (the hands carry the wall's 1.0).
    query, inspector = _query(scenario)
    rail = inspector.GetProximityProperties(_geometry(inspector, "handrail_collision"))
    hand = [g for g in inspector.GetAllGeometryIds(Role.kProximity)
            if "right_hand" in inspector.GetName(g)]
    hand_friction = inspector.GetProximityProperties(hand[0]).GetProperty(
        "material", "coulomb_friction")
    combined = CalcContactFrictionFromSurfaceProperties(
        hand_friction, rail.GetProperty("material", "coulomb_friction"))
    assert combined.static_friction() == pytest.approx(0.7, rel=1e-12)
    # The footstep planner keeps the feet off both: y >= -0.65 + 0.35 and y <= 0.53 - 0.3.
    planes = scenario.environment().no_step_half_planes()
    assert len(planes) == 2
    np.testing.assert_allclose(planes[1].normal_xy, [0.0, -1.0], atol=1e-12)
    assert planes[1].offset_m == pytest.approx(-(0.55 - 0.02 - 0.3), abs=1e-12)
    # The hand planner of the scenario's diagram holds the rail's candidates ...
    _, handles = build_diagram(scenario)
    assert [c.name for c in handles.hand_planner.candidates] == [
        "mid", "low", "rail_back", "rail_front"]
    # ... and the MIQP picks the rail for a ZMP shift only a push from the +y side gives:
    # 60 N along -y at the rail's back point (eq. 7 by hand through lipm.delta_zmp). The
    # wall, which can only push +y, cannot make it (f_y >= 0 and |f_z| <= f_y keep
    # p_z f_y + 0.65 f_z > 0, a shift of the other sign).
    candidates = scenario.contact_candidates()
    rail = next(c for c in candidates if c.name == "rail_back")
    K, mass = 8, 60.0
    com = np.tile([0.0, 0.0, 0.9], (K, 1))
    cdd = np.zeros((K, 2))
    shift = delta_zmp(mass, com, cdd, rail.position, np.array([0.0, -60.0, 0.0]))
    plan = plan_contact(candidates, shift, com, cdd, mass=mass, kappa=1.0)
    assert plan.name in rail_names
    # Its forces give the shift (eq. 7 again), inside the chosen cone, and cost no more
    # than the 60 N push we know works (f_n^2 = 3600 N^2 per step).
    chosen = candidates[plan.index]
    np.testing.assert_allclose(delta_zmp(mass, com, cdd, chosen.position, plan.forces),
                               shift, atol=1e-9)
    assert np.all(chosen.cone_violation(plan.forces) <= 1e-9)
    assert plan.cost <= K * 3600.0 + 1e-6
    walls_only = plan_contact(candidates[:2], shift, com, cdd, mass=mass, kappa=1.0)
    assert walls_only.index is None


def test_box_and_panel_geometry_passes_through_their_candidates():
    box = ("{kind: box, name: crate, position_m: [0.2, -0.5, 0.0], size_m: [0.5, 1.0, 0.9], "
           "friction_mu: 0.9, candidates: [{name: crate_face, position_m: [0.0, 0.1, 0.7]}, "
           "{name: crate_edge, position_m: [-0.02, -0.2, 0.9], normal: [1.0, 0.0, 1.0]}]}")
    panel = ("{kind: panel, name: easel, position_m: [0.0, 0.6, 1.0], yaw_rad: "
             "-1.5707963267948966, tilt_rad: 0.5, candidates: [{name: easel_mid, "
             "position_m: [0.1, -0.1]}]}")
    scenario = load_scenario(None, "default", f"{{surfaces: [{WALL}, {box}, {panel}]}}")
    assert [type(s).kind for s in scenario.surfaces] == ["wall", "box", "panel"]
    for offset, distance in _distances_along_normals(scenario, "crate_collision",
                                                     {"crate_face"}):
        assert distance == pytest.approx(offset, abs=1e-9)
    # The edge point sits on the top face (z_A = 0.9), 2 cm behind the front face; its
    # normal leans out of both faces: 5 cm along it is a = 5 / sqrt(2) cm above the top
    # and a - 2 cm in front of the front face, so hypot(a - 0.02, a) from the top edge.
    (_, edge), (_, out) = _distances_along_normals(scenario, "crate_collision",
                                                   {"crate_edge"})
    assert edge == pytest.approx(0.0, abs=1e-9)
    a = 0.05 / math.sqrt(2.0)
    assert out == pytest.approx(math.hypot(a - 0.02, a), abs=1e-9)
    for offset, distance in _distances_along_normals(scenario, "easel_collision",
                                                     {"easel_mid"}):
        assert distance == pytest.approx(offset, abs=1e-9)
    # The panel's normal: yaw -pi/2 turns x_A to -y; the tilt of 0.5 rad lifts it by
    # 0.5 rad: n = (0, -cos 0.5, sin 0.5).
    easel = scenario.environment().find_candidate("easel_mid")
    np.testing.assert_allclose(easel.normal, [0.0, -math.cos(0.5), math.sin(0.5)],
                               atol=1e-12)
    # Its point: the face centre + 0.1 along y_A (world +x) - 0.1 along the tilted z_A.
    z_A = np.array([0.0, math.sin(0.5), math.cos(0.5)])
    np.testing.assert_allclose(easel.position, np.array([0.1, 0.6, 1.0]) - 0.1 * z_A,
                               atol=1e-12)
    # Footstep half-planes: the crate's front face y = -0.5 (+0.35), the panel's
    # horizontal normal -y through its centre y = 0.6 (-0.35).
    planes = scenario.environment().no_step_half_planes()
    assert planes[1].offset_m == pytest.approx(-0.5 + 0.35, abs=1e-12)
    np.testing.assert_allclose(planes[2].normal_xy, [0.0, -1.0], atol=1e-12)
    assert planes[2].offset_m == pytest.approx(-0.6 + 0.35, abs=1e-12)


def test_scenario_yaml_round_trip_keeps_every_surface(tmp_path):
    box = ("{kind: box, name: crate, candidates: [{name: top, position_m: [-0.3, 0.0, 0.8], "
           "normal: [0.0, 0.0, 1.0]}]}")
    scenario = load_scenario(None, "default", f"{{surfaces: [{WALL}, {box}, {RAIL}]}}")
    path = tmp_path / "scenario.yaml"
    path.write_text(scenario.to_yaml())
    again = load_scenario(path)
    assert again.surfaces == scenario.surfaces
    assert [c.name for c in again.contact_candidates()] == ["mid", "low", "top", "rail_back",
                                                            "rail_front"]


@pytest.mark.parametrize("text, message", [
    ("wall:\n  friction_mu: 0.5\n", "unknown field wall (not in Scenario)"),
    ("surfaces:\n  - {kind: shelf}\n", "known: ["),
    ("surfaces: {kind: wall}\n", "must be a list of surfaces"),
    ("surfaces:\n  - {kind: box, candidates: [{name: a, position_m: [0.3, 0.0, 0.5]}]}\n",
     "from the box's surface"),
    ("surfaces:\n  - {kind: box, candidates: [{name: a, position_m: [0.0, 0.0, 0.5], "
     "normal: [-1.0, 0.0, 0.0]}]}\n", "out of the box"),
    ("surfaces:\n  - {kind: panel, tilt_rad: 1.6}\n", "surfaces[0].tilt_rad"),
    ("surfaces:\n  - {kind: panel, candidates: [{name: a, position_m: [0.0, 0.5]}]}\n",
     "must lie on the face"),
])
def test_bad_surfaces_in_a_file_are_one_line_config_errors(tmp_path, text, message):
    path = tmp_path / "scenario.yaml"
    path.write_text("task: stand\n" + text)
    with pytest.raises(ConfigError) as error:
        load_scenario(path)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_the_environment_refuses_what_is_not_a_surface():
    with pytest.raises(ConfigError, match="not a registered surface"):
        Environment([object()]).validate()
    with pytest.raises(ConfigError, match="surfaces\\[1\\].name='box'"):
        Environment([BoxConfig(), BoxConfig()]).validate()
    assert Environment([PanelConfig()]).hand_friction_mu == 1.0


def test_the_reduced_model_leans_on_the_handrail_of_one_test_file():
    """The handrail kind of ``tests/handrail_surface.py`` (no package file knows it) in a
    reduced scenario (plant: lipm) with nothing else beside the robot: the shipped
    lipm_push push toward it (+y) needs the hand, the planner picks a rail candidate, the
    hand touches it and the robot stands; without the hand the same push falls (so the
    rail, not stepping, saved it). The humanoid builds the same rail (the tests above)."""
    from drake_handmpc.running.closed_loop import run_closed_loop

    text = (f"{{surfaces: [{RAIL}], simulation: {{duration_s: 4.0}}}}")
    scenario = load_scenario(None, "lipm_push", scenario_text=text)
    assert [type(s).kind for s in scenario.surfaces] == ["handrail"]
    result = run_closed_loop(scenario)
    summary = result["summary"]
    assert summary["chosen_contact"] in ("rail_back", "rail_front")
    assert summary["contact_time_s"] is not None and not summary["fell"]
    scenario.hand_enabled = False
    assert run_closed_loop(scenario)["summary"]["fell"]
