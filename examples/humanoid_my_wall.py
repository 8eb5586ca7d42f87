"""The humanoid with the whole walking stack, next to a wall you define.

Takes the shipped ``default`` scenario (robot, gait, MPC, whole-body controller, the push
toward the wall), replaces its surfaces by a wall of your own (closer, shorter, three
candidates, one of them slippery), adds the scenario's systems to your own ``DiagramBuilder`` with
``populate_diagram``, adds a logger of your own on the wrist force sensor, and simulates.
Run from the repository root::

    python examples/humanoid_my_wall.py                 # 4 s: push at 2 s, reach, lean
    python examples/humanoid_my_wall.py --duration 0.5  # just build and start
"""

import argparse
import math

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

import drake_handmpc as dh


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=4.0, help="simulated time, s")
    args = parser.parse_args()

    scenario = dh.load_scenario(None, "default")
    # A wall on the robot's right (-y), facing it (yaw pi/2: its normal points to +y).
    # Candidates are in the wall frame: x on the surface, y along it, z up (meters).
    scenario.surfaces = [dh.WallConfig(
        position_m=[0.0, -0.62], yaw_rad=math.pi / 2, size_m=[0.1, 2.0, 1.6],
        candidates=[
            dh.CandidateConfig(name="shoulder_height", position_m=[0.0, 0.0, 1.15],
                               max_normal_force_n=400.0),
            dh.CandidateConfig(name="low", position_m=[0.0, 0.05, 0.9],
                               max_normal_force_n=400.0),
            # A slippery patch: the planner assumes mu 0.2, the simulation gives it 0.2.
            dh.CandidateConfig(name="slippery", position_m=[0.0, -0.2, 1.0], mu=0.2,
                               surface_mu=0.2, max_normal_force_n=400.0),
        ])]
    scenario.simulation.duration_s = args.duration
    scenario = scenario.validate()

    builder = DiagramBuilder()
    handles = dh.populate_diagram(builder, scenario)  # plant, MPC, planner, controller, ...
    wrist = LogVectorOutput(handles.station.GetOutputPort("hand_force_measured"), builder, 0.01)
    diagram = builder.Build()

    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    handles.plant.SetPositions(handles.plant.GetMyMutableContextFromRoot(context), handles.q0)
    simulator.AdvanceTo(args.duration)

    force = np.linalg.norm(wrist.FindLog(context).data(), axis=0)
    chosen = handles.loggers["chosen_contact"].FindLog(context).data()[0]
    names = [c.name for c in scenario.contact_candidates()]
    picked = sorted({names[int(i)] for i in chosen if i >= 0})
    pelvis_z = handles.loggers["fall_signals"].FindLog(context).data()[0, -1]
    print(f"{args.duration:.1f} s simulated: chosen contact(s) {picked or 'none'}, "
          f"max wrist force {force.max():.0f} N, pelvis height {pelvis_z:.2f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
