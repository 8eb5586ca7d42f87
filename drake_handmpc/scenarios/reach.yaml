# Standing next to a wall on the robot's right; the right hand reaches a candidate and
# holds a 30 N normal force for 2 s.
reach:
  name: reach
  task: reach
  surfaces:
    - kind: wall
      position_m: [0.0, -0.65]
      yaw_rad: 1.5707963267948966
      size_m: [0.1, 3.0, 2.0]
      friction_mu: 1.0
      candidates:
        - {name: mid, position_m: [0.0, 0.0, 1.1], normal: [1.0, 0.0, 0.0], mu: 1.0, max_normal_force_n: 200.0}
        - {name: front, position_m: [0.0, -0.2, 1.1], normal: [1.0, 0.0, 0.0], mu: 1.0, max_normal_force_n: 200.0}
        - {name: low, position_m: [0.0, 0.0, 0.9], normal: [1.0, 0.0, 0.0], mu: 1.0, max_normal_force_n: 200.0}
  hand:
    side: right
    reach:
      candidate: mid
      start_s: 0.5
      approach_s: 1.0
      force_n: 30.0
      hold_s: 2.0
  simulation:
    duration_s: 4.5
