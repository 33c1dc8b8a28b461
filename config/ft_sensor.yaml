# ft_sensor: The two ATI Net F/T sensors (RDT over UDP): one wrench per sensor packet.
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop ft_sensor --ros-args --params-file config/ft_sensor.yaml
/**:
  ros__parameters:
    # tare every sensor from its first records; changeable while running
    bias_on_start: false
    # sensor IP; read at start
    elbow.address: 127.0.0.1
    # counts per N; read at start
    elbow.counts_per_force: 1000000.0
    # counts per N m; read at start
    elbow.counts_per_torque: 1000000.0
    # sensor frame; read at start
    elbow.frame_id: elbow_ft
    # RDT UDP port, 1 .. 65535; read at start
    elbow.port: 49152
    # rclpy executor, run alone: events | single; read at start
    executor: single
    # sensor IP; read at start
    hand.address: 127.0.0.1
    # counts per N; read at start
    hand.counts_per_force: 1000000.0
    # counts per N m; read at start
    hand.counts_per_torque: 1000000.0
    # sensor frame; read at start
    hand.frame_id: hand_ft
    # RDT UDP port, 1 .. 65535; read at start
    hand.port: 49153
    # first-order low-pass cut-off, 0 = off [Hz], >= 0; changeable while running
    lowpass_hz: 0.0
    # sensor names; read at start
    sensors: [elbow, hand]
    # no record for this long -> stale [s], >= 0.0001; changeable while running
    stale_timeout_s: 0.01
    # RDT transport: udp | inprocess (inprocess: lockstep); read at start
    transport: udp
