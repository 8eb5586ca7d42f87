# Walking in place driven by the Stage-1 MPC (paper gait: 1.0 s single, 0.1 s double support).
walk_in_place:
  name: walk_in_place
  task: walk
  walk_velocity_mps: [0.0, 0.0]
  surfaces: []  # open ground
  simulation:
    duration_s: 10.0
