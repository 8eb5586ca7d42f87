"""Library use: two wall patches, one slippery and one grippy; which one does the hand take?

Builds the reduced-model closed loop of ``drake-handmpc lipm-push`` with a custom wall
(candidates at the same heights, the ones ahead of the robot with mu = 0.15, the ones
behind with mu = 1.0), pushes the robot toward the wall, and prints the contact the
planner chose, the largest tangential-to-normal ratio of the applied hand force, and
whether the robot stayed up. Run from the repository root::

    python examples/friction_choice.py --out out/friction_choice
    python examples/friction_choice.py --out out/friction_choice --duration 2.5

Writes ``summary.json`` into ``--out``.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from drake_handmpc import CandidateConfig, lipm_push_scenario, place_wall, run_closed_loop


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("out/friction_choice"))
    parser.add_argument("--wall-y", type=float, default=0.75, help="wall face y, m")
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time, s")
    args = parser.parse_args()

    # The shipped lipm_push scenario (its wall on the robot's left, facing -y) with other
    # candidates. In the wall's frame a point (0, a, z) is at x = a along the wall.
    scenario = lipm_push_scenario(duration_s=args.duration)
    (wall,) = scenario.surfaces
    wall.candidates = [
        CandidateConfig(name=f"mu{mu:.2f}_x{x:+.2f}_z{z:.1f}", position_m=[0.0, x, z], mu=mu,
                        max_normal_force_n=300.0)
        for x, mu in ((0.25, 0.15), (-0.25, 1.0)) for z in (0.9, 1.1)]
    place_wall(wall, args.wall_y)
    result = run_closed_loop(scenario.validate())
    log = result["log"]
    force = log.hand_force_true
    in_contact = log.hand_contact[:, 0] > 0.5
    ratio = 0.0
    if in_contact.any():
        normal = -force[in_contact, 1]  # the wall pushes toward -y
        tangential = np.linalg.norm(force[in_contact][:, [0, 2]], axis=1)
        pushing = normal > 1.0
        if pushing.any():
            ratio = float(np.max(tangential[pushing] / normal[pushing]))
    summary = {**result["summary"], "max_tangential_over_normal": ratio}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"chosen contact: {summary['chosen_contact']}, fell: {summary['fell']}, "
          f"max |f_t| / f_n = {ratio:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
