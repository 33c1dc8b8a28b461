# `make demo`: bringup.yaml with the rates a 2-core host sustains for the whole graph
# (docs/node-graph.md: measured rates). The plant itself still runs at 1 kHz.
mock_hardware:
  ros__parameters:
    rate_hz: 1000.0
    can_interface: socketcand
    socketcand_port: 29536
    elbow: {port: 49152}
    hand: {port: 49153}
    ft_rate_hz: 250.0
    scenario: sinusoid
    truth_rate_hz: 100.0
motor_driver:
  ros__parameters:
    can_interface: socketcand
    socketcand_port: 29536
    rate_hz: 250.0
    command_timeout_s: 0.1
    silent_timeout_s: 0.2            # the emulated motors share 2 cores with 7 processes
    stiffness_nm_rad: [50.0, 50.0, 50.0, 50.0]  # MIT kp in the firmware (Table IV Kp)
    damping_nm_s_rad: [5.0, 5.0, 5.0, 5.0]      # MIT kd: kd_max of an AK10-9 (Table IV: 20)
ft_sensor:
  ros__parameters:
    elbow: {address: 127.0.0.1, port: 49152, frame_id: elbow_ft}
    hand: {address: 127.0.0.1, port: 49153, frame_id: hand_ft}
    stale_timeout_s: 0.1
momentum_observer:
  ros__parameters:
    armature_kgm2: [0.05, 0.05, 0.05, 0.05]
    wrench_timeout_s: 0.1
controller:
  ros__parameters:
    mode: pd_mo
    # The PD of Table IV needs the 1 kHz loop: at 150-250 Hz with 10-30 ms of transport
    # delay the elbow (M ~ 0.05 kg m^2) chatters. Here the PD runs in the motors (MIT kp, kd
    # towards q_ref, q_ref': motor_driver.stiffness_nm_rad / damping_nm_s_rad) and this node
    # sends g (+ friction, + RBF) as feed-forward, so its own gains are 0.
    kp_nm_rad: [0.0, 0.0, 0.0, 0.0]
    kd_nm_s_rad: [0.0, 0.0, 0.0, 0.0]
    reference_timeout_s: 0.1
    friction_timeout_s: 0.1
    feedback_timeout_s: 0.1
admittance:
  ros__parameters:
    # lower admittance than the simulation's 0.2 / 1.0: with a 10-30 ms loop delay (a loaded 2-core host)
    # 0.2 / 1.0 pushes back on the arm (paper: high admittance can break passivity)
    inertia_kgm2: [0.5, 0.5, 0.5, 0.5]
    damping_nm_s_rad: [2.0, 2.0, 2.0, 2.0]
    stiffness_nm_rad: [0.0, 0.0, 0.0, 0.0]
# --teleop: the exoskeleton leads a simulated follower that meets a floor 1 cm below the
# hand's home position (exo_base z = -0.550 m) while the mock arm moves
teleop_bridge:
  ros__parameters:
    force_scale: 0.5
    feedback_torque_limit_nm: 5.0
    link_timeout_s: 0.1
    passivity: true
remote_sim:
  ros__parameters:
    rate_hz: 500.0
    delay_s: 0.025                  # 50 ms round trip, added in the application
    wall_point_m: [0.0, 0.0, -0.56]
    wall_normal: [0.0, 0.0, -1.0]   # pointing into the floor
    wall_stiffness_n_m: 2000.0
