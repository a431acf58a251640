# Parameters of the `replay` node (ros2 run elm_footstep replay --ros-args --params-file config/replay.yaml -p bag:=DIR).
/**:
  ros__parameters:
    bag: ""                         # required: a bag directory or .mcap file
    rate: 1.0                       # playback speed factor
    start_offset_s: 0.0
    duration_s: 0.0                 # 0 = to the end
    loop: false
    topics: []                      # [] = every topic of the bag
    clock: true                     # publish /clock so use_sim_time nodes follow the bag's time
    clock_rate_hz: 100.0
    wait_for_subscribers_s: 0.0
    delay_s: 0.0                    # pause before each pass (discovery settles before the first message)
    queue_depth: 100
    wait_for_acked_s: 2.0           # at the end, wait for reliable subscribers to acknowledge the last messages
