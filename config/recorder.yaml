# recorder: Records the session to an MCAP bag; subscribes every `/exo`, `/teleop`, `/mock` and `/diagnostics` topic it discovers (or `topics`).
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop recorder --ros-args --params-file config/recorder.yaml
/**:
  ros__parameters:
    # MCAP chunk size, >= 1024; read at start
    chunk_size_bytes: 262144
    # none | zstd | lz4; read at start
    compression: zstd
    # how often to look for new topics, >= 0.01; read at start
    discovery_period_s: 0.5
    # rclpy executor, run alone: events | single; read at start
    executor: single
    # split after this long (0 = never), >= 0; read at start
    max_bag_duration_s: 0.0
    # split above this size (0 = never), >= 0; read at start
    max_bag_size_bytes: 0
    # messages waiting for the bag writer process, at most (beyond: dropped, counted as lost), >= 1048576; read at start
    max_queue_bytes: 268435456
    # bag directory (must not exist or be empty); read at start
    # output: session_<start time>
    # topics to record; empty = every /exo /teleop /mock /diagnostics topic; read at start
    topics: ['']
