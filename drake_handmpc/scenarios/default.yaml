# The demo: walking in place next to a wall on the robot's right, pushed toward
# the wall; the planner picks a candidate and the right hand helps the recovery.
default:
  name: default
  task: demo
  walk_velocity_mps: [0.0, 0.0]
  whole_body:
    hand: right
    # Stiff enough that the palm reaches the wall in about 0.3 s; with softer gains the
    # CoM diverged toward the wall before the hand got there.
    hand_position: {kp: 400.0, kd: 40.0, weight: 200.0}
    # The paper's force feedback gain P, tuned on this demo: 0.5 bounced off the wall
    # more often, 0.1 tracked the planned force less closely.
    force_feedback_gain: 0.25
  push:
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
  reach:
    # Palm target 1 cm into the surface (a target at the surface stops just short of it
    # and contact came only when the body fell in).
    press_depth_m: 0.01
  contact_planner:
    arm_length: 0.6
  simulation:
    duration_s: 6.0
