"""Every example in examples/ runs as a user would run it (a fresh interpreter), with
shortened durations, and does what its docstring says."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name: str, *args: str) -> str:
    env = dict(os.environ)
    root = str(EXAMPLES.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True,
                          text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_every_example_is_tested():
    tested = {"mpc_in_my_diagram.py", "humanoid_my_wall.py", "planner_in_my_system.py",
              "friction_choice.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_mpc_in_my_diagram_walks_forward():
    out = run_example("mpc_in_my_diagram.py", "--duration", "2.0")
    match = re.search(r"walked (-?[\d.]+) m forward .* (\d+) MPC solves, (\d+) failed, "
                      r"fell: (\w+)", out)
    assert match, out
    walked, solves, failed, fell = match.groups()
    # 2 s at a 0.1 s period: 20 or 21 solves; the 0.2 m/s command moves the CoM forward.
    assert int(solves) in (20, 21) and int(failed) == 0 and fell == "False"
    assert 0.05 < float(walked) < 0.4


def test_humanoid_my_wall_builds_and_stands():
    out = run_example("humanoid_my_wall.py", "--duration", "0.4")
    match = re.search(r"pelvis height ([\d.]+) m", out)
    assert match, out
    assert 0.6 < float(match.group(1)) < 1.0  # standing (nominal about 0.78 m)


def test_planner_in_my_system_forces_give_the_requested_zmp_shift():
    """The printed first forces, put through the ZMP map (paper eq. 7) at the chosen
    candidate, give back the requested Delta Z (2 cm, then 6 cm, toward -y)."""
    from drake_handmpc.core.lipm import delta_zmp

    out = run_example("planner_in_my_system.py")
    points = {"grippy_high": (0.0, 0.6, 1.1), "grippy_low": (0.0, 0.6, 0.9),
              "slippery_ahead": (0.25, 0.6, 1.0)}
    rows = re.findall(r"t = ([\d.]+) s: contact +(\w+), first force \[ *(\S+) +(\S+) +(\S+)\]",
                      out)
    assert len(rows) == 7, out
    for t, name, *force in rows:
        t = float(t)
        # The log lags one 0.1 s update: the request of time t - 0.1 s.
        request = 0.0 if t < 0.25 else (0.02 if t < 0.45 else 0.06)
        if request == 0.0:
            assert name == "none", (t, name)
            continue
        assert name in points, (t, name)
        shift = delta_zmp(62.5, np.array([0.0, 0.0, 0.78]), np.zeros(2),
                          np.array(points[name]), np.array(force, dtype=float))
        # Forces are printed to 0.1 N: 0.1 N x 1.1 m / 613 N is below 0.3 mm.
        np.testing.assert_allclose(shift, [0.0, -request], atol=3e-4)


def test_friction_choice_takes_the_grippy_patch(tmp_path):
    out_dir = tmp_path / "friction"
    out = run_example("friction_choice.py", "--out", str(out_dir), "--duration", "2.5")
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["chosen_contact"] is not None and "mu1.00" in summary["chosen_contact"], out
    assert not summary["fell"]
    # The applied force stays inside the chosen patch's cone (mu = 1) to the printed digits.
    assert summary["max_tangential_over_normal"] <= 1.0 + 1e-6
