"""A second Stage-1 planner, the support-hold planner, chosen from YAML alone: the same
one-line entry ``mpc: {kind: support_hold}`` runs it through ``demo`` (the humanoid),
``lipm-push`` (the reduced model) and ``push-sweep``, with no package file changed and
no Python written. Each run's summary carries the planner's own keys (no terminal
condition, no slack bound), which the LIPM MPC would have filled."""

import json

import pytest

from drake_handmpc.cli import main
from drake_handmpc.core.errors import ConfigError
from drake_handmpc.scenarios.scenario import load_scenario
from drake_handmpc.walking.support_hold import SupportHoldConfig, SupportHoldPlanner

STAGE1 = "mpc: {kind: support_hold, jerk_weight: 0.0002}"

DEMO = f"""\
name: demo_support_hold
task: demo
{STAGE1}
push: {{force_n: 60.0, start_s: 0.4, duration_s: 0.1, direction: [0.0, -1.0]}}
surfaces:
  - kind: wall
    position_m: [0.0, -0.65]
    candidates:
      - {{name: mid, position_m: [0.0, 0.0, 1.1], max_normal_force_n: 400.0}}
contact_planner: {{arm_length: 0.6}}
simulation: {{duration_s: 1.5}}
"""

LIPM = f"""\
name: lipm_support_hold
plant: lipm
task: demo
{STAGE1}
hand: {{side: left}}
push: {{force_n: 40.0, start_s: 0.5, duration_s: 0.1, direction: [0.0, 1.0]}}
surfaces:
  - kind: wall
    position_m: [0.0, 0.75]
    yaw_rad: -1.5707963267948966
    candidates:
      - {{name: mid, position_m: [0.0, 0.0, 1.1], max_normal_force_n: 300.0}}
simulation: {{duration_s: 2.0, log_period_s: 0.005}}
"""


def test_the_kind_selects_the_planner_and_its_fields():
    scenario = load_scenario(None, "lipm_push", scenario_text="{" + STAGE1 + "}")
    assert scenario.mpc == SupportHoldConfig(jerk_weight=0.0002)
    # Without a kind the entry sets fields of the scenario's current kind.
    again = load_scenario(None, "lipm_push",
                          scenario_text="{mpc: {kind: support_hold}}")
    assert type(again.mpc) is SupportHoldConfig
    with pytest.raises(ConfigError, match=r"mpc.terminal \(not in SupportHoldConfig\)"):
        load_scenario(None, "lipm_push",
                      scenario_text="{mpc: {kind: support_hold, terminal: none}}")
    with pytest.raises(ConfigError, match="mpc.kind='dcm_mpc' is not a Stage-1 kind"):
        load_scenario(None, "lipm_push", scenario_text="{mpc: {kind: dcm_mpc}}")
    # A scenario written back to YAML names its kind and loads back equal.
    from pydrake.common.yaml import yaml_load

    assert yaml_load(data=scenario.to_yaml())["mpc"]["kind"] == "support_hold"


def test_support_hold_from_yaml_through_demo_lipm_push_and_push_sweep(tmp_path):
    demo_file, lipm_file = tmp_path / "demo.yaml", tmp_path / "lipm.yaml"
    demo_file.write_text(DEMO)
    lipm_file.write_text(LIPM)

    out = tmp_path / "demo"
    assert main(["demo", "--scenario", str(demo_file), "--no-animation", "--no-progress",
                 "--out", str(out)]) == 0
    demo = json.loads((out / "summary.json").read_text())
    assert demo["stage1_terminal"] is None and demo["slack_bound_m"] is None
    assert not demo["fell"] and demo["mpc_failures"] == 0

    out = tmp_path / "lipm_push"
    assert main(["lipm-push", "--scenario", str(lipm_file), "--no-progress",
                 "--out", str(out)]) == 0
    push = json.loads((out / "summary.json").read_text())
    assert push["stage1_terminal"] is None and push["slack_bound_m"] is None
    assert push["mpc_failures"] == 0 and push["sim_time_s"] > 0.0

    out = tmp_path / "sweep"
    assert main(["push-sweep", "--plant", "lipm", "--phases", "0.4", "--distances", "1",
                 "--force-max", "80", "--force-tol", "40", "--grid-points", "0",
                 "--baselines", "strongest", "--stage1", "{" + STAGE1 + "}",
                 "--no-progress", "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["n_failed"] == 0 and results["n_recorded"] == 2
    assert "support_hold" in results["settings"]["stage1"]


def test_the_planner_is_the_support_hold_one():
    """What the YAML entry builds (the planner table, keyed by kind)."""
    from drake_handmpc.walking.planner import make_walking_planner, stage1_kind

    config = load_scenario(None, "lipm_push", scenario_text="{" + STAGE1 + "}").mpc
    assert stage1_kind(config) == "support_hold"
    assert isinstance(make_walking_planner(config), SupportHoldPlanner)


def test_a_reduced_scenario_is_refused_by_the_humanoid_commands(tmp_path):
    """A plant: lipm scenario given to a humanoid command fails in one line before any
    simulation (it would otherwise run the humanoid under the reduced scenario's name),
    and a humanoid scenario given to lipm-push likewise."""
    lipm_file = tmp_path / "lipm.yaml"
    lipm_file.write_text(LIPM)
    assert main(["demo", "--scenario", str(lipm_file), "--no-animation",
                 "--out", str(tmp_path / "demo")]) == 2
    assert not (tmp_path / "demo" / "summary.json").exists()
    demo_file = tmp_path / "demo.yaml"
    demo_file.write_text(DEMO)
    assert main(["lipm-push", "--scenario", str(demo_file),
                 "--out", str(tmp_path / "push")]) == 2
