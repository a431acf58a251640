# Unitree Go1 (13.1 kg, legs 0.213 + 0.213 m): the model in go1.xml is written from the vendor's
# published numbers (each cited there). The controller is StarlETH's walking trot (sim_bridge), tuned
# here for a robot half as heavy and a third shorter; what is not named keeps StarlETH's value
# (config/sim.yaml, config/cost.yaml). No public source gives a walking-trot tuning for Go1: every
# gain below is an estimate, scaled from StarlETH's (mass ratio 0.49, height ratio 0.68, Froude time
# ratio sqrt(0.68) = 0.83) and checked with `elm-footstep bench trot --robot go1`.
# The keys are documented in sim_bridge/robots.py.
name: go1
title: Go1
scene: scene.xml
scene_with_ball: scene_ball.xml
legs: [FR, FL, RR, RL]  # the robot's own names and order (unitree_ros, menagerie)
knees: [backward, backward, backward, backward]  # calf joint range -2.818 ... -0.888 rad on all four
names:
  joints: ["{leg}_hip_joint", "{leg}_thigh_joint", "{leg}_calf_joint"]
  hip_body: "{leg}_hip"
  thigh_body: "{leg}_thigh"
  shank_body: "{leg}_calf"
  foot: "{leg}_foot"
  foot_touch: "{leg}_touch"
  base_body: base
  root_joint: root
  torso_geom: torso
  torso_touch: torso_touch
  stand_keyframe: stand
sim:
  controller:
    nominal_height_m: 0.28  # the stand keyframe: 0.285 m (GO1.md: CH's nominal 0.28 m)
    contact_threshold_n: 5.0  # StarlETH's 10 N x the mass ratio
    balance_com: true  # the trunk's CoM lies 21 mm ahead of and 2 mm left of its origin (U)
    gait:  # StarlETH's timing x 0.83 (equal Froude number)
      cycle_at_rest_s: 0.66
      cycle_at_max_s: 0.39
      touchdown_offsets: [0.5, 0.0, 0.0, 0.5]  # diagonal pairs FL+RR and FR+RL (the leg order above)
    vmc:  # forces x the mass ratio; torques x ~0.15 (the trunk's pitch inertia 0.063 vs 0.393 kg m^2)
      kp_n_per_m: [0.0, 320.0, 300.0]
      kd_ns_per_m: [100.0, 50.0, 60.0]  # heading: with kff 12 the speed ratio is 0.93-1.05 (0.2-1.0 m/s)
      kff_ns_per_m: [12.0, 0.0, 0.0]
      kp_nm_per_rad: [60.0, 40.0, 0.0]
      kd_nms_per_rad: [1.5, 2.0, 15.0]
    swing:
      apex_height_m: 0.06  # StarlETH's 0.09 m x the height ratio
      kp_nm_per_rad: [40.0, 40.0, 40.0]
      kd_nms_per_rad: [1.0, 1.0, 1.0]
      max_joint_velocity_radps: 20.0  # U: 30.1 / 30.1 / 20.06 rad/s
    force:
      min_normal_force_n: 1.0
  failure:
    min_height_m: 0.14  # half the nominal height, as StarlETH's 0.20 of 0.41 m
cost:
  nominal_height_m: 0.28
  hip_radius_m: 0.194  # |(0.1881, 0.04675)|, the abduction joints' distance from the centre
  max_joint_velocity_radps: 20.0  # U's knee limit 20.06 rad/s
  max_power_w: 150.0  # estimate: StarlETH's (23.7 N m x 30.1 rad/s = 713 W peak per joint)
actuators:  # electric motor + gearbox (U), not StarlETH's series-elastic drives
  torque_limit_nm: 23.7  # U: hip and thigh (the knee's 35.55 N m is the MJCF's ctrlrange)
  no_load_speed_radps: 30.1  # U's velocity limit of the hip and thigh
  torque_lag_s: 0.0025  # estimate: one control tick of current-loop lag
protocol:  # the paper's impulse ranges x the mass ratio 13.1 / 26.82, calibrated as StarlETH's (docs/calibration.md)
  ix_range_kgmps: [-9.8, 9.8]
  iy_range_kgmps: [0.0, 7.3]
  # x 2.5: the IP rule fails 31 % of 400 cases of seed 41 (Go1's calibration seed; x 1: 1.5 %, x 2: 12 %,
  # x 3: 45 % of 200), as StarlETH's x 3 gives 28 %; the default of `evaluate --robot go1`
  impulse_scale: 2.5
