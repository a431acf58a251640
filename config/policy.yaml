# Parameters of the `policy` node (ros2 run elm_footstep policy --ros-args --params-file config/policy.yaml).
/**:
  ros__parameters:
    model: ""                   # a policy name (docs/commands.md: ip, ip-base:medium_tuned, ...) or an SLFN file (.xml / .slfn); "" = the shipped model
    robot: ""                   # the robot whose states arrive; "" = the model card's (StarlETH for a rule)
    cmd_vel_stamped: false
    cmd_vel_timeout_s: 0.5
    state_timeout_s: 0.5
    marker_rate_hz: 20.0
    state_queue_depth: 40       # keep-last depth of odom/gait_state (100 ms at 400 Hz): a stall shorter than that loses no state
    diagnostics_period_s: 1.0
    executor: events            # events (rclpy EventsExecutor: about half the round-trip latency) | single (SingleThreadedExecutor)
