# The humanoid stands still under the whole-body controller (no wall, no push).
stand:
  name: stand
  task: stand
  surfaces: []  # open ground
  simulation:
    duration_s: 10.0
