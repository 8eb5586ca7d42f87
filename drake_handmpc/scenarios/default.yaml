# The demo: walking in place next to a wall on the robot's right, pushed toward
# the wall; the planner picks a candidate and the right hand helps the recovery.
default: &default
  name: default
  task: demo
  walk_velocity_mps: [0.0, 0.0]
  whole_body: &default_whole_body
    # Stiff enough that the palm reaches the wall in about 0.3 s; with softer gains the
    # CoM diverged toward the wall before the hand got there.
    hand_position: &default_hand_position {kp: 400.0, kd: 40.0, weight: 200.0}
    # The paper's force feedback gain P, tuned on this demo: 0.5 bounced off the wall
    # more often, 0.1 tracked the planned force less closely.
    force_feedback_gain: 0.25
  push: &default_push
    force_n: 150.0
    start_s: 2.0
    duration_s: 0.1
    direction: [0.0, -1.0]
  surfaces:
    - kind: wall
      position_m: [0.0, -0.65]
      yaw_rad: 1.5707963267948966
      size_m: [0.1, 3.0, 2.0]
      friction_mu: 1.0
      candidates:
        - {name: back, position_m: [0.0, 0.25, 1.1], normal: [1.0, 0.0, 0.0], mu: 1.0, max_normal_force_n: 400.0}
        - {name: mid, position_m: [0.0, 0.0, 1.1], normal: [1.0, 0.0, 0.0], mu: 1.0, max_normal_force_n: 400.0}
        - {name: front, position_m: [0.0, -0.25, 1.1], normal: [1.0, 0.0, 0.0], mu: 1.0, max_normal_force_n: 400.0}
        - {name: mid_low, position_m: [0.0, 0.0, 0.9], normal: [1.0, 0.0, 0.0], mu: 1.0, max_normal_force_n: 400.0}
  hand: &default_hand
    side: right
    # Palm target 1 cm into the surface (a target at the surface stops just short of it
    # and contact came only when the body fell in).
    press_depth_m: 0.01
  contact_planner:
    arm_length: 0.6
  simulation: &default_simulation
    duration_s: 6.0

# The robustness cases: the demo with only its candidates or its wrist sensor changed
# (and random_seed 7). drake_handmpc.running.closed_loop.robustness_scenario loads them by case.

# A slippery patch (mu 0.1) where the demo's hand went and a grippy one 0.15 m further
# forward, 2 cm proud of the wall; a push with a component along the wall needs a
# tangential hand force (about 0.3 of the normal one) the slippery patch cannot hold. The
# palm is held along the patch where it touched (with the default 10 N preload: at a few
# newtons the hand slid along the small patch and off it).
default_low_friction:
  <<: *default
  name: default_low_friction
  push: {<<: *default_push, direction: [0.3, -1.0]}
  whole_body:
    <<: *default_whole_body
    hand_position: {<<: *default_hand_position, contact_kp: 100.0}
  surfaces:
    - kind: wall
      position_m: [0.0, -0.65]
      yaw_rad: 1.5707963267948966
      size_m: [0.1, 3.0, 2.0]
      friction_mu: 1.0
      candidates:
        - {name: slippery, position_m: [0.02, 0.0, 0.9], mu: 0.1, surface_mu: 0.1, max_normal_force_n: 400.0}
        - {name: grippy, position_m: [0.02, -0.15, 0.9], mu: 1.0, surface_mu: 1.0, max_normal_force_n: 400.0}
  simulation: {<<: *default_simulation, random_seed: 7}

# Two candidates whose surfaces are rotated by +-30 degrees about the vertical, 5 cm proud
# of the wall. The planner assumes mu 0.7 on them: its pyramid reaches sqrt(2) mu f_n
# along a diagonal, and with mu 1 the planned force leaned at 0.96 of the real cone and
# the hand slid off. contact_kp 150: 100 still let the palm slip on the tilted patch.
default_rotated:
  <<: *default
  name: default_rotated
  whole_body:
    <<: *default_whole_body
    hand_position: {<<: *default_hand_position, contact_kp: 150.0}
  surfaces:
    - kind: wall
      position_m: [0.0, -0.65]
      yaw_rad: 1.5707963267948966
      size_m: [0.1, 3.0, 2.0]
      friction_mu: 1.0
      candidates:
        - {name: rotated_plus30, position_m: [0.05, -0.1, 0.9], normal: [0.8660254037844387, 0.49999999999999994, 0.0], mu: 0.7, max_normal_force_n: 400.0}
        - {name: rotated_minus30, position_m: [0.05, 0.1, 0.9], normal: [0.8660254037844387, -0.49999999999999994, 0.0], mu: 0.7, max_normal_force_n: 400.0}
  simulation: {<<: *default_simulation, random_seed: 7}

# Two candidates 1.2 m along the wall at 1.9 m height: out of reach, the robot steps alone.
default_unreachable:
  <<: *default
  name: default_unreachable
  surfaces:
    - kind: wall
      position_m: [0.0, -0.65]
      yaw_rad: 1.5707963267948966
      size_m: [0.1, 3.0, 2.0]
      friction_mu: 1.0
      candidates:
        - {name: far_0, position_m: [0.0, -1.2, 1.9]}
        - {name: far_1, position_m: [0.0, 1.2, 1.9]}
  simulation: {<<: *default_simulation, random_seed: 7}

# The demo's candidates, a noisy (2 N per axis) and biased wrist force sensor.
default_sensor_noise:
  <<: *default
  name: default_sensor_noise
  simulation:
    <<: *default_simulation
    random_seed: 7
    hand_force_noise_std_n: 2.0
    hand_force_bias_n: [1.5, -1.5, 1.0]
