# Walking in place driven by the Stage-1 MPC (paper gait: 1.0 s single, 0.1 s double support).
walk_in_place:
  name: walk_in_place
  task: walk
  walk_velocity_mps: [0.0, 0.0]
  whole_body:
    # Measured on this machine: weights com 100 / posture 0.5 let the posture task resist
    # CoM motion (CoM velocity 5-8 % behind the plan, walking fell within 3 s; reaching
    # left 1.2 cm CoM error and +24 % hand force). com 2000 / posture 0.02 track the CoM
    # to ~3 mm and the hand force to < 1 %.
    com: {weight: 2000.0}
    posture: {weight: 0.02}
  surfaces: []  # open ground
  simulation:
    duration_s: 10.0
