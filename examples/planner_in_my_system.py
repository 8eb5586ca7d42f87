"""The hand-contact planner (the paper's MIQP) called from a LeafSystem of your own.

``MyContactChooser`` reads a requested ZMP shift Delta Z (what the walking MPC could not
give with the feet alone) and the CoM, and every 0.1 s asks ``plan_contact`` which wall
candidate and which force trajectory realize it at least cost; its state and output are
the chosen candidate's index and the first planned force. The request here grows like a
push arriving: no shift, then 2 cm, then 6 cm. A wall pushing on the hand moves the ZMP
away from the wall, so for a wall on the left (+y) the shift points to -y. Run from the
repository root::

    python examples/planner_in_my_system.py
    python examples/planner_in_my_system.py --duration 0.35
"""

import argparse

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

import drake_handmpc as dh

MASS_KG = 62.5
HORIZON_STEPS = 16


class MyContactChooser(LeafSystem):
    """Inputs ``delta_zmp`` (2,) m and ``com_position`` (3,) m; output ``choice`` (4,):
    the chosen candidate index (-1: none) and its first planned force on the robot (N)."""

    def __init__(self, candidates, period_s: float = 0.1):
        super().__init__()
        self._candidates = candidates
        self.DeclareVectorInputPort("delta_zmp", 2)
        self.DeclareVectorInputPort("com_position", 3)
        state = self.DeclareDiscreteState(BasicVector([-1.0, 0.0, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._choose)
        self.DeclareStateOutputPort("choice", state)

    def _choose(self, context, discrete_state):
        delta = self.get_input_port(0).Eval(context)
        com = self.get_input_port(1).Eval(context)
        if np.linalg.norm(delta) < 1e-4:  # nothing asked of the hand
            discrete_state.set_value([-1.0, 0.0, 0.0, 0.0])
            return
        # The same shift and CoM over the whole horizon, no CoM acceleration.
        plan = dh.plan_contact(
            self._candidates, np.tile(delta, (HORIZON_STEPS, 1)),
            np.tile(com, (HORIZON_STEPS, 1)), np.zeros((HORIZON_STEPS, 2)),
            mass=MASS_KG, kappa=1.0)
        if plan.index is None:
            discrete_state.set_value([-1.0, 0.0, 0.0, 0.0])
        else:
            discrete_state.set_value([float(plan.index), *plan.forces[0]])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=0.65, help="simulated time, s")
    args = parser.parse_args()

    # A wall on the robot's left, its face the plane y = 0.6, facing -y (toward the robot).
    candidates = [
        dh.ContactCandidate.from_normal((x, 0.6, z), (0.0, -1.0, 0.0), mu, 300.0, name)
        for x, z, mu, name in ((0.0, 1.1, 1.0, "grippy_high"), (0.0, 0.9, 1.0, "grippy_low"),
                               (0.25, 1.0, 0.2, "slippery_ahead"))
    ]
    builder = DiagramBuilder()
    chooser = builder.AddSystem(MyContactChooser(candidates))
    # Delta Z away from the wall (-y): 0, then 2 cm from 0.2 s, then 6 cm from 0.4 s.
    request = PiecewisePolynomial.ZeroOrderHold(
        [0.0, 0.2, 0.4, 10.0], np.array([[0.0, 0.0, 0.0, 0.0], [0.0, -0.02, -0.06, -0.06]]))
    builder.Connect(builder.AddSystem(TrajectorySource(request)).get_output_port(),
                    chooser.get_input_port(0))
    builder.Connect(builder.AddSystem(ConstantVectorSource([0.0, 0.0, 0.78])).get_output_port(),
                    chooser.get_input_port(1))
    log = LogVectorOutput(chooser.get_output_port(), builder, 0.1)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(args.duration)

    # The logger samples just before each update: a line shows the choice made 0.1 s before.
    data = log.FindLog(simulator.get_context())
    for t, (index, *force) in zip(data.sample_times(), data.data().T, strict=True):
        name = candidates[int(index)].name if index >= 0 else "none"
        print(f"t = {t:.1f} s: contact {name:>14}, first force "
              f"[{force[0]:6.1f} {force[1]:6.1f} {force[2]:6.1f}] N")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
