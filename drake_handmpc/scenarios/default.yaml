# The demo: walking in place next to a wall on the robot's right, pushed toward
# the wall; the planner picks a candidate and the right hand helps the recovery.
default:
  name: default
  task: demo
  walk_velocity_mps: [0.0, 0.0]
  whole_body:
    hand: right
    # Measured while tuning the demo: with hand kp 150 / kd 25 / weight 20 the palm took
    # 0.6 s to reach the wall while the CoM diverged toward it; 400 / 40 / 200 reach in
    # about 0.3 s. A weight of 50 with these gains fell (contact bounced, 38 onsets).
    hand_position: {kp: 400.0, kd: 40.0, weight: 200.0}
    # Force feedback gain P of the paper's law, measured on this demo with the hand
    # contact phase (6 s, one run each): P = 0.25: 9 touches in 2 contact episodes,
    # normal-force RMS error 4.7 N, peak 193 N for 205 N planned. With the sensor force
    # low-passed (5 ms) before the feedback: P = 0.5: 22 touches in 3 episodes, 4.3 N;
    # 0.25: 6 in 2, 5.2 N; 0.1: 6 in 2, 6.2 N. (Before the contact phase: P = 0.5 gave
    # 12.3 N and a 193 N peak, 0.25 24.3 N, 0 fell at 5.9 s.)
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
