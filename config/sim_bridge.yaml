# Parameters of the `sim_bridge` node (ros2 run elm_footstep sim_bridge --ros-args --params-file config/sim_bridge.yaml).
# Topics and message conventions: elm_footstep/messages.py. Controller parameters live in sim.yaml / cost.yaml.
/**:
  ros__parameters:
    rate_factor: 1.0            # simulated s per wall s; 0 = as fast as possible
    publish_every_ticks: 1      # state every control tick: 400 Hz
    marker_rate_hz: 20.0        # footholds/markers and footholds/swing (planned swing trajectories)
    tf_rate_hz: 50.0            # /tf where tf2_msgs is installed (full ROS); 0 = off, 400 = every state
    cmd_vel_stamped: false      # true: geometry_msgs/TwistStamped on cmd_vel
    cmd_vel_timeout_s: 0.5      # silent cmd_vel -> command decays to zero
    foothold_timeout_s: 0.1     # stale footholds (by stamp or arrival) -> the built-in IP rule steps
    momentum_budget_kgmps: 200.0         # impulse + throw_ball: at most this much momentum at once, N s
    momentum_refill_kgmps_per_s: 50.0    # ... refilled at this rate (N s per simulated s); beyond: refused
    robot: starleth             # starleth | go1 | a robot folder's path (MJCF scene + robot.yaml)
    physics: nominal            # nominal | perturbed | KEY=VALUE,... (timestep, friction, contact_timeconst, torso_mass)
    sim_config: ""              # on top of the robot's, e.g. the installed share/elm_footstep/config/sim.yaml
    cost_config: ""
    reset_on_fall: true
    duration_s: 0.0             # 0 = run until stopped
    odom_frame: odom
    base_frame: base
    round_trip_from_s: 0.0      # s of sim time not timed (warm-up) in the round-trip figures
    stats_file: ""
    executor: events            # events (rclpy EventsExecutor) | single (SingleThreadedExecutor)
