# motor_driver: MIT-mode CAN motors: joint states out, torque commands in, with the limits, watchdog and faults it always enforces (docs/devices.md).
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop motor_driver --ros-args --params-file config/motor_driver.yaml
/**:
  ros__parameters:
    # CAN channel; read at start
    can_channel: can0
    # python-can interface: socketcan, virtual, socketcand; read at start
    can_interface: socketcan
    # watchdog: zero torque without a fresh command [s], 0.0001 .. 10; changeable while running
    command_timeout_s: 0.02
    # per joint: damping run in the motor firmware (MIT kd) towards the command velocity; 0 = none [N m s/rad]; changeable while running
    damping_nm_s_rad: [0.0, 0.0, 0.0, 0.0]
    # per motor: motor direction +1 / -1; read at start
    direction: [1, 1, 1, 1]
    # rclpy executor, run alone: events | single; read at start
    executor: single
    # firmware gains fade in / out over this [s], 0 .. 10; read at start
    impedance_ramp_s: 0.2
    # joint names, chain order; read at start
    joints: [shoulder_1, shoulder_2, shoulder_3, elbow]
    # per motor: kd range max; read at start
    kd_max: [5.0, 5.0, 5.0, 5.0]
    # per motor: kp range max; read at start
    kp_max: [500.0, 500.0, 500.0, 500.0]
    # write command latencies [s] (.npy) here at exit (benchmarks); read at start
    latency_log: ''
    # channel per motor; empty = can_channel; read at start
    motor_channels: ['', '', '', '']
    # CAN id per joint; read at start
    motor_ids: [1, 2, 3, 4]
    # per motor: position range +- [rad]; read at start
    p_max: [12.5, 12.5, 12.5, 12.5]
    # upper joint limits; only lowered at run time [rad]; changeable while running
    q_max_rad: [1.57, 2.0, 1.57, 2.2]
    # lower joint limits; only raised at run time [rad]; changeable while running
    q_min_rad: [-1.57, -0.5, -1.57, 0.0]
    # command/state loop rate [Hz], 1 .. 5000; read at start
    rate_hz: 1000.0
    # each cycle, wait this long at most for the replies to the previous frames still missing (0 = never wait) [s], 0 .. 0.01; read at start
    reply_wait_s: 0.0003
    # a motor unanswered this long faults the chain, counted only over time the driver itself ran on schedule [s], 0.0001 .. 10; read at start
    silent_timeout_s: 0.02
    # socketcand daemon host; read at start
    socketcand_host: 127.0.0.1
    # socketcand daemon port, 1 .. 65535; read at start
    socketcand_port: 29536
    # per joint: stiffness run in the motor firmware (MIT kp) towards the command position; 0 = none [N m/rad]; changeable while running
    stiffness_nm_rad: [0.0, 0.0, 0.0, 0.0]
    # per motor: torque range +- [N m]; read at start
    t_max: [65.0, 65.0, 65.0, 65.0]
    # SCHED_FIFO priority of its own loop thread (alone, not in the real-time loop); 0 = normal scheduling, 0 .. 99; read at start
    thread_priority: 0
    # joint torque limit, always enforced; only lowered at run time [N m], 1e-06 .. 1000; changeable while running
    torque_limit_nm: 20.0
    # per motor: joint pulley / motor pulley; read at start
    transmission_ratio: [1.0, 1.0, 1.0, 1.0]
    # per motor: velocity range +- [rad/s]; read at start
    v_max: [50.0, 50.0, 50.0, 50.0]
    # joint speed limit, always enforced; only lowered at run time [rad/s], 1e-06 .. 100; changeable while running
    velocity_limit_rad_s: 1.0
    # per motor: joint angle at motor zero [rad]; read at start
    zero_offset_rad: [0.0, 0.0, 0.0, 0.0]
