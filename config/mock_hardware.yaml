# mock_hardware defaults
/**:
  ros__parameters:
    rate_hz: 1000.0
    can_interface: socketcand       # virtual (drivers in this process) | socketcand
    can_channel: can0
    lockstep: false                 # true: stepped by the loop (compose --lockstep), no threads
    rdt_transport: udp              # udp | inprocess (lockstep)
    socketcand_port: 29536
    motor_ids: [1, 2, 3, 4]
    direction: [1, 1, 1, 1]
    zero_offset_rad: [0.0, 0.0, 0.0, 0.0]
    transmission_ratio: [1.0, 1.0, 1.0, 1.0]
    sensors: [elbow, hand]
    elbow: {port: 49152}
    hand: {port: 49153}
    ft_rate_hz: 1000.0
    counts_per_force: 1000000.0
    counts_per_torque: 1000000.0
    scenario: idle                  # idle | sinusoid | circle | random_smooth
    seed: 0
    truth_rate_hz: 100.0
    thread_priority: 60
    motor_can_timeout_s: 0.1
    fault_silent_motor: 0
    fault_error_motor: 0
    fault_error_code: 1
    fault_sensor_stall: ''
    fault_sensor_saturate: ''
    fault_garbage: false
