"""The Stage-1 walking MPC driving the reduced LIPM plant, in your own DiagramBuilder.

``WalkingMpcSystem`` is an ordinary Drake LeafSystem: it reads the CoM state, replans the
CoM jerk and the footsteps every 0.1 s, and outputs the desired CoM and the footstep plan.
Here it drives ``LipmPlant`` (the reduced robot) walking forward at 0.2 m/s, with a
``VectorLogSink`` on the CoM. Run from the repository root::

    python examples/mpc_in_my_diagram.py            # 6 s walk
    python examples/mpc_in_my_diagram.py --duration 1.5
"""

import argparse

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

import drake_handmpc as dh


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time, s")
    args = parser.parse_args()

    robot, gait, mpc = dh.RobotConfig(), dh.GaitConfig(), dh.MpcConfig()
    builder = DiagramBuilder()
    walking_mpc = builder.AddSystem(dh.WalkingMpcSystem.from_config(
        robot=robot, gait=gait, mpc=mpc, reference_velocity_xy=(0.2, 0.0)))
    feet = walking_mpc.mpc.initial_footholds()
    plant = builder.AddSystem(dh.LipmPlant(
        robot=robot, initial_footholds=np.vstack([feet.left_xy, feet.right_xy]),
        initial_com_xy=0.5 * (feet.left_xy + feet.right_xy),
        update_period_s=mpc.period_s / 10))
    # The loop: CoM state -> MPC -> desired CoM and footsteps -> plant.
    builder.Connect(plant.get_com_state_output_port(), walking_mpc.get_com_state_input_port())
    builder.Connect(walking_mpc.get_com_desired_output_port(),
                    plant.get_com_desired_input_port())
    builder.Connect(walking_mpc.get_footstep_plan_output_port(),
                    plant.get_footstep_plan_input_port())
    # No hand here: the MPC's reach delay N_D is the horizon N, which means no hand shift
    # anywhere in the plan (a smaller N_D would let the MPC plan a hand force nothing
    # applies).
    reach_delay = builder.AddSystem(ConstantVectorSource([float(mpc.horizon_steps)]))
    builder.Connect(reach_delay.get_output_port(),
                    walking_mpc.get_reach_delay_steps_input_port())
    com_log = LogVectorOutput(plant.get_com_state_output_port(), builder, 0.01)
    diagram = builder.Build()

    simulator = Simulator(diagram)
    simulator.AdvanceTo(args.duration)
    context = simulator.get_context()
    com = com_log.FindLog(context).data()
    mpc_context = walking_mpc.GetMyContextFromRoot(context)
    fallen = plant.get_fallen_output_port().Eval(plant.GetMyContextFromRoot(context))[0] > 0.5
    print(f"walked {com[0, -1] - com[0, 0]:.2f} m forward in {args.duration:.1f} s "
          f"(mean {(com[0, -1] - com[0, 0]) / args.duration:.2f} m/s), "
          f"{walking_mpc.solve_count(mpc_context)} MPC solves, "
          f"{walking_mpc.failure_count(mpc_context)} failed, fell: {bool(fallen)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
