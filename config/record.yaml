# Parameters of the `record` node (ros2 run elm_footstep record --ros-args --params-file config/record.yaml).
# Records the robot's state, the commands and the footholds: the topics the trainer's bags hold too.
/**:
  ros__parameters:
    output: ""                      # "" = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory
    topics:                         # NAME (type from the graph) or NAME:pkg/msg/Type; [] = every topic
      - /clock                      # topics and types: elm_footstep/messages.py
      - /joint_states
      - /odom
      - /imu/data
      - /gait_state
      - /cmd_vel
      - /footholds
      - /footholds/markers
      - /footholds/swing
      - /robot_description          # the URDF (transient local)
      - /tf                         # published by the sim bridge where tf2_msgs is installed
      - /impulse
      - /throw_ball
    exclude: ["/rosout", "/parameter_events"]   # only used when topics is []
    discovery_period_s: 0.5
    max_duration_s: 0.0             # 0 = until Ctrl-C / SIGTERM
    compression: none               # none keeps every complete message of a recorder killed mid-write
    chunk_size: 262144
    flush_period_s: 1.0
    max_bag_size: 0                 # bytes: split into NAME_1.mcap, NAME_2.mcap... when a file reaches it; 0 = one file
    max_bag_duration: 0.0           # s: split when a file's messages span this long; 0 = never
    overwrite: false
    trim_padding: true
    tf_from_state: false            # true on pip-only installs (no tf2_msgs): /tf derived from /odom + /joint_states
    tf_rate_hz: 50.0
    robot: starleth             # the robot whose /tf is derived from the states (starleth | go1 | a folder)
