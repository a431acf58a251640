# Parameters of the `teleop` node (ros2 run elm_footstep teleop --ros-args --params-file config/teleop.yaml).
# Speeds on the scale of the StarlETH demo, which commands up to 0.4 m/s forward and 0.25 rad/s yaw.
/**:
  ros__parameters:
    speed: 0.2                      # m/s, initial linear speed (q/z, w/x change it by 10 %)
    turn: 0.25                      # rad/s, initial angular speed (q/z, e/c)
    speed_limit: 0.6                # m/s
    turn_limit: 1.0                 # rad/s
    stamped: false                  # true: geometry_msgs/TwistStamped
    frame_id: base                  # frame of TwistStamped: the robot's base (elm_footstep/messages.py)
    topic: cmd_vel
    repeat_rate_hz: 10.0            # keeps the sim bridge's cmd_vel watchdog fed between key presses
