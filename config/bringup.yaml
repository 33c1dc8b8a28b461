# exo-teleop bringup: one ROS parameter file, one section per node (the same file can be
# given to each `ros2 run exo_teleop NODE --ros-args --params-file bringup.yaml`).
# With motor_driver.can_interface socketcan the bringup talks to the real devices and does
# not start mock_hardware; otherwise mock_hardware stands in for motors and sensors.
mock_hardware:
  ros__parameters:
    rate_hz: 1000.0
    can_interface: socketcand
    socketcand_port: 29536
    elbow: {port: 49152}
    hand: {port: 49153}
    ft_rate_hz: 1000.0
    scenario: sinusoid              # idle | sinusoid | circle | random_smooth | detached
    truth_rate_hz: 100.0
    thread_priority: 40             # the emulated devices SCHED_FIFO below the loop (50): at
                                    # 60 they took the loop from 908 to 599 Hz recorded; at
                                    # normal scheduling the host starved them and the stale
                                    # states drove the commands to the torque limit (0.1-0.6 %
                                    # of a 20 s session; none at 40). mock_hardware.yaml: 60
rt_loop:                            # the real-time loop process (--topology loop, the default)
  ros__parameters:                  # (rate_hz: the bringup sets it to motor_driver.rate_hz)
    thread_priority: 50             # SCHED_FIFO 1..99 for the loop thread (needs root or
                                    # CAP_SYS_NICE; else normal, said on /diagnostics); 0 = off
    cpu_affinity: [-1]              # CPUs of the loop thread; [-1] = any
    freeze_gc: true
    broadcast: true                 # the loop's topics reach outside subscribers through the
                                    # broadcaster process (docs/node-graph.md), never from the
                                    # loop thread
    outside_rate_hz: 50.0           # per publisher, for outside subscribers; 0 = every message
    outside_full_rate: ['']         # topics that go out at every message ('' = none)
    broadcast_priority: 31          # SCHED_FIFO of the broadcaster: below the loop and the mock,
                                    # above an outside client (which must not starve it)
    # the cycle's order (docs/node-graph.md, "The cycle, declared"): the composed nodes are
    # built and run in this order; an input from a node later in it must be declared
    chain: [mock_hardware, motor_driver, ft_sensor, momentum_observer, admittance, trajectory,
            controller, teleop_bridge, recorder]
    previous_cycle: ['controller:/teleop/feedback_torque']  # the bridge runs after it
    at_write: ['motor_driver:/exo/command']  # sent at the write stage, after the chain
motor_driver:
  ros__parameters:
    can_interface: socketcand       # socketcan (real motors) | virtual | socketcand (mock)
    can_channel: can0
    socketcand_host: 127.0.0.1
    socketcand_port: 29536
    rate_hz: 1000.0
    thread_priority: 50             # its own loop thread (--topology separate), as rt_loop's
    command_timeout_s: 0.05
    silent_timeout_s: 0.1           # real motors: 0.02; the emulated ones share 2 cores
    torque_limit_nm: 20.0
    velocity_limit_rad_s: 1.0
ft_sensor:
  ros__parameters:
    sensors: [elbow, hand]
    elbow: {address: 127.0.0.1, port: 49152, frame_id: elbow_ft}
    hand: {address: 127.0.0.1, port: 49153, frame_id: hand_ft}
    stale_timeout_s: 0.05
momentum_observer:
  ros__parameters:
    gain_per_s: [15.0, 15.0, 15.0, 15.0]
    armature_kgm2: [0.05, 0.05, 0.05, 0.05]
    wrench_timeout_s: 0.05
controller:
  ros__parameters:
    mode: pd_mo                     # zero | pd | pd_mo | rbf
    kp_nm_rad: [50.0, 50.0, 50.0, 50.0]
    kd_nm_s_rad: [20.0, 20.0, 20.0, 20.0]
    torque_limit_nm: 20.0
    rbf.n_centres: 50
    blend_s: 0.2
    reference_timeout_s: 0.05
admittance:
  ros__parameters:
    inertia_kgm2: [0.2, 0.2, 0.2, 0.2]
    damping_nm_s_rad: [1.0, 1.0, 1.0, 1.0]
    stiffness_nm_rad: [0.0, 0.0, 0.0, 0.0]
    anchor_at_enable: true
trajectory:
  ros__parameters:
    radius_m: 0.05
    period_s: 4.0
    approach_s: 2.0
teleop_bridge:
  ros__parameters:
    remote_joints: [shoulder_1, shoulder_2, shoulder_3, elbow]
    workspace_scale: 1.0
    follower_frame_id: tool
    follower_rotation_rpy: [0.0, 0.0, 0.0]
    force_scale: 0.5
    feedback_torque_limit_nm: 5.0
    link_timeout_s: 0.1
    passivity: true
remote_sim:
  ros__parameters:
    delay_s: 0.0
    wall_point_m: [0.0, 0.0, -0.56]
    wall_normal: [0.0, 0.0, -1.0]
    wall_stiffness_n_m: 2000.0
