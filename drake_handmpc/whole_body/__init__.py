"""The controller: the 1 kHz whole-body inverse-dynamics controller of the humanoid.

- :mod:`.controller`: ``WholeBodyController``, the LeafSystem;
- :mod:`.config`: ``WholeBodyControllerConfig``, one gain group per task;
- :mod:`.kinematics`, :mod:`.pinocchio_kinematics`: per-tick kinematics from Drake or from
  Pinocchio (the humanoid's URDF);
- :mod:`.support`: the support phase from the footstep plan;
- :mod:`.qp`: the inverse-dynamics QP;
- :mod:`.tasks`: one task per module and the ordered task stack.

May import: core, hand (the hand's command), stations (the humanoid model).
"""
