# motor_driver defaults (ros2 run exo_teleop motor_driver --ros-args --params-file this)
/**:
  ros__parameters:
    joints: [shoulder_1, shoulder_2, shoulder_3, elbow]
    motor_ids: [1, 2, 3, 4]
    can_interface: socketcan        # socketcan | virtual | socketcand
    can_channel: can0
    motor_channels: ['', '', '', '']  # per motor; empty = can_channel (e.g. [can0, can0, can1, can1])
    socketcand_host: 127.0.0.1
    socketcand_port: 29536
    rate_hz: 1000.0
    command_timeout_s: 0.02
    silent_timeout_s: 0.02
    thread_priority: 0              # SCHED_FIFO of its own loop thread when alone (0 = normal)
    reply_wait_s: 0.0003            # wait at most this for replies still missing each cycle
    torque_limit_nm: 20.0
    velocity_limit_rad_s: 1.0
    stiffness_nm_rad: [0.0, 0.0, 0.0, 0.0]  # PD in the firmware (MIT kp); 0 = pure torque
    damping_nm_s_rad: [0.0, 0.0, 0.0, 0.0]  # (MIT kd), towards the command's position/velocity
    impedance_ramp_s: 0.2
    latency_log: ''                         # benchmarks: command latencies to this .npy
    q_min_rad: [-1.57, -0.5, -1.57, 0.0]
    q_max_rad: [1.57, 2.0, 1.57, 2.2]
    # per motor (AK10-9 ranges)
    p_max: [12.5, 12.5, 12.5, 12.5]
    v_max: [50.0, 50.0, 50.0, 50.0]
    t_max: [65.0, 65.0, 65.0, 65.0]
    kp_max: [500.0, 500.0, 500.0, 500.0]
    kd_max: [5.0, 5.0, 5.0, 5.0]
    direction: [1, 1, 1, 1]
    zero_offset_rad: [0.0, 0.0, 0.0, 0.0]
    transmission_ratio: [1.0, 1.0, 1.0, 1.0]
