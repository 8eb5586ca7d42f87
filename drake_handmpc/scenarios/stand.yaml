# The humanoid stands still under the whole-body controller (no wall, no push).
stand:
  name: stand
  task: stand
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
