# StarlETH simulation + onboard trot controller (sim_bridge). Generated from the dataclass
# defaults by `python -m sim_bridge.config`; sources and units in sim_bridge/controller.py.
/**:
  ros__parameters:
    physics: nominal
    controller:
      control_period_s: 0.0025
      nominal_height_m: 0.41
      contact_threshold_n: 10.0
      late_liftoff_phase: 0.3
      early_touchdown_phase: 0.6
      stand_before_trot_s: 0.25
      slip_speed_mps: 0.3
      stance_weight_drop: [0.7, 1.0, 0.15]
      stride_gravity_compensation: true
      balance_com: false
      gait:
        cycle_at_rest_s: 0.8
        cycle_at_max_s: 0.47
        duty_at_rest: 0.5
        duty_at_max: 0.4
        adaptation_speed_mps: 0.8
        touchdown_offsets: [0.0, 0.5, 0.5, 0.0]
      vmc:
        kp_n_per_m: [0.0, 640.0, 600.0]
        kd_ns_per_m: [150.0, 100.0, 120.0]
        kff_ns_per_m: [60.0, 0.0, 0.0]
        kp_nm_per_rad: [400.0, 200.0, 0.0]
        kd_nms_per_rad: [6.0, 9.0, 100.0]
        kff_nms_per_rad: [0.0, 0.0, 0.0]
      swing:
        apex_height_m: 0.09
        apex_phase: 0.5
        heading_blend_end_phase: 0.6
        lateral_blend_start_phase: 0.3
        lateral_blend_span: 0.5
        kp_nm_per_rad: [80.0, 80.0, 80.0]
        kd_nms_per_rad: [2.0, 2.0, 2.0]
        lost_contact_depth_m: 0.01
        max_joint_velocity_radps: 10.0
      force:
        friction_coefficient: 0.7
        min_normal_force_n: 2.0
        wrench_weights: [1.0, 1.0, 1.0, 20.0, 20.0, 5.0]
        regularisation: 1.0e-05
      command: {max_heading_mps: 1.0, max_lateral_mps: 0.3, max_turning_radps: 0.8,
        heading_accel_mps2: 1.0, lateral_accel_mps2: 1.0, turning_accel_radps2: 2.0}
    failure: {torso_contact_n: 1.0, min_height_m: 0.2, max_tilt_rad: 1.0, max_speed_mps: 20.0}
