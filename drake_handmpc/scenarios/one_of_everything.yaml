# Every option at once, for the smoke tests (not a tuned run): the demo's walk with the
# hand contact planner, the hand force inside the whole-body QP, hydroelastic contact,
# a noisy and biased wrist sensor, a candidate on a patch rotated 30 degrees about the
# vertical, and the LIPM model read from the plant instead of the robot block.
one_of_everything:
  name: one_of_everything
  task: demo
  robot_from_plant: true
  whole_body:
    hand_force_mode: in_qp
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
        - {name: mid, position_m: [0.0, 0.0, 1.1], normal: [1.0, 0.0, 0.0], mu: 1.0, max_normal_force_n: 400.0}
        # cos 30 deg, sin 30 deg: the patch faces 30 degrees toward the robot's front.
        - {name: rotated, position_m: [0.0, -0.25, 1.1], normal: [0.866, -0.5, 0.0], mu: 0.8, surface_mu: 0.8, max_normal_force_n: 400.0}
  hand:
    side: right
    press_depth_m: 0.01
  contact_planner:
    arm_length: 0.6
  simulation:
    plant_config:
      time_step: 0.001
      contact_model: hydroelastic_with_fallback
      discrete_contact_approximation: sap
    duration_s: 3.0
    random_seed: 7
    hand_force_noise_std_n: 2.0
    hand_force_bias_n: [0.5, -0.5, 0.0]
