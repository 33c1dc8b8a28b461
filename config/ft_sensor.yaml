# ft_sensor defaults (the mock serves 127.0.0.1:49152 and :49153)
/**:
  ros__parameters:
    sensors: [elbow, hand]
    bias_on_start: false
    stale_timeout_s: 0.01
    lowpass_hz: 0.0
    transport: udp                  # udp | inprocess (lockstep: the mock in this process)
    elbow:
      address: 127.0.0.1
      port: 49152
      frame_id: elbow_ft
      counts_per_force: 1000000.0
      counts_per_torque: 1000000.0
    hand:
      address: 127.0.0.1
      port: 49153
      frame_id: hand_ft
      counts_per_force: 1000000.0
      counts_per_torque: 1000000.0
