# The reduced model (plant: lipm): the Stage-1 MPC on the LIPM point mass, with a
# kinematic hand on the robot's left. lipm-push runs lipm_push, lipm-walk runs lipm_walk.

# Walking in place next to a wall on the robot's left (its face at y = 0.75 m, facing
# the robot), pushed toward it at 1.7 s (0.7 s into the first single support, on the
# wall-side foot); nine candidates in a 3 x 3 grid on the face.
lipm_push:
  name: lipm_push
  plant: lipm
  task: demo
  hand: {side: left}
  push: {force_n: 135.0, start_s: 1.7, duration_s: 0.1, direction: [0.0, 1.0]}
  contact_planner: {arm_length: 0.75}
  surfaces:
    - kind: wall
      # Yaw -pi/2: the frame's x axis (the face's outward normal) points along -y, its
      # y axis along +x; a candidate at (0, a, z) in the wall frame is at (a, 0.75, z).
      position_m: [0.0, 0.75]
      yaw_rad: -1.5707963267948966
      size_m: [0.1, 3.0, 2.0]
      candidates:
        - {name: x-0.3_z0.9, position_m: [0.0, -0.3, 0.9], mu: 1.0, max_normal_force_n: 300.0}
        - {name: x+0.0_z0.9, position_m: [0.0, 0.0, 0.9], mu: 1.0, max_normal_force_n: 300.0}
        - {name: x+0.3_z0.9, position_m: [0.0, 0.3, 0.9], mu: 1.0, max_normal_force_n: 300.0}
        - {name: x-0.3_z1.1, position_m: [0.0, -0.3, 1.1], mu: 1.0, max_normal_force_n: 300.0}
        - {name: x+0.0_z1.1, position_m: [0.0, 0.0, 1.1], mu: 1.0, max_normal_force_n: 300.0}
        - {name: x+0.3_z1.1, position_m: [0.0, 0.3, 1.1], mu: 1.0, max_normal_force_n: 300.0}
        - {name: x-0.3_z1.3, position_m: [0.0, -0.3, 1.3], mu: 1.0, max_normal_force_n: 300.0}
        - {name: x+0.0_z1.3, position_m: [0.0, 0.0, 1.3], mu: 1.0, max_normal_force_n: 300.0}
        - {name: x+0.3_z1.3, position_m: [0.0, 0.3, 1.3], mu: 1.0, max_normal_force_n: 300.0}
  simulation: {duration_s: 6.0, log_period_s: 0.005}

# Walking in place on open ground, no hand; lipm-walk's flags set the velocity, the push,
# a no-step line, N_D and the MPC. Slack is free from the fifth MPC step on (N_D = 4), as
# if a hand could act 0.4 s into the plan.
lipm_walk:
  name: lipm_walk
  plant: lipm
  task: walk
  hand_enabled: false
  walk_reach_delay_steps: 4
  push: {force_n: 0.0, start_s: 2.7, duration_s: 0.1, direction: [1.0, 0.0]}
  surfaces: []
  simulation: {duration_s: 10.0, log_period_s: 0.005}
