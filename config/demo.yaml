# `make demo`: bringup.yaml with the rates this 2-core VM sustains for the whole graph
# (README "Node graph": measured rates). The plant itself still runs at 1 kHz.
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
    silent_cycles_fault: 25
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
    # Kd 20 (Table IV) needs the 1 kHz loop: at 150-250 Hz with a few ms of transport delay
    # the elbow (M ~ 0.06 kg m^2) chatters; 4 N m s/rad is stable here (README).
    kd_nm_s_rad: [4.0, 4.0, 4.0, 4.0]
    reference_timeout_s: 0.1
    friction_timeout_s: 0.1
    feedback_timeout_s: 0.1
admittance:
  ros__parameters:
    inertia_kgm2: [0.2, 0.2, 0.2, 0.2]
    damping_nm_s_rad: [1.0, 1.0, 1.0, 1.0]
    stiffness_nm_rad: [0.0, 0.0, 0.0, 0.0]
