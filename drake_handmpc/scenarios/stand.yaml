# The humanoid stands still under the whole-body controller (no wall, no push).
stand:
  name: stand
  task: stand
  wall:
    enabled: false
  simulation:
    duration_s: 10.0
