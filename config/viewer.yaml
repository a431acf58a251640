# Parameters of the `viewer` node (ros2 run elm_footstep viewer --ros-args --params-file config/viewer.yaml),
# the Foxglove WebSocket server (pip install '.[viewer]'). Foxglove: Open connection -> ws://localhost:8765.
/**:
  ros__parameters:
    host: 127.0.0.1                 # 0.0.0.0 serves every interface
    port: 8765                      # 0 = any free port (the log says which)
    tf_source: auto                 # auto | graph (the sim bridge's /tf, needs tf2_msgs) | state (from /odom + /joint_states) | off
    tf_rate_hz: 50.0                # /tf derived from the state, Hz of sim time (0 = every state)
    robot: starleth                 # the robot whose /tf and scene are drawn (starleth | go1 | a folder)
    time_rate_hz: 50.0              # sim time broadcast to the clients
    # topics: the sim bridge's topics by default (elm_footstep/nodes/viewer.py DEFAULT_TOPICS)
