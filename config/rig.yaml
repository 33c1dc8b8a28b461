# exo-teleop rig check / bringup on the real devices: the motors on socketcan, the two ATI
# Net F/T sensors at their addresses, and first-run limits well below the paper's (20 N m,
# docs/paper.md): raise them once the rig has passed `exo-teleop rig check`.
#   exo-teleop rig check                       (this file; the devices of the rig)
#   exo-teleop rig check --hardware mock       (the same, on mock_hardware wired like it)
#   exo-teleop bringup --config config/rig.yaml
motor_driver:
  ros__parameters:
    can_interface: socketcan
    can_channel: can0
    motor_ids: [1, 2, 3, 4]           # CAN id per joint: shoulder_1, shoulder_2, shoulder_3, elbow
    direction: [1, 1, 1, 1]           # -1 for a motor mounted the other way round
    transmission_ratio: [1.0, 1.0, 1.0, 1.0]
    zero_offset_rad: [0.3, 0.8, 0.6, 1.2]  # the motors were zeroed at rig_check.posture_rad
    torque_limit_nm: 5.0              # first run (the paper: 20)
    velocity_limit_rad_s: 0.5         # first run (default 1.0)
    command_timeout_s: 0.02
    silent_timeout_s: 0.02
ft_sensor:
  ros__parameters:
    sensors: [elbow, hand]
    elbow: {address: 192.168.1.1, port: 49152, frame_id: elbow_ft}
    hand: {address: 192.168.1.2, port: 49152, frame_id: hand_ft}
    bias_on_start: true
rig_check:
  ros__parameters:
    posture_rad: [0.3, 0.8, 0.6, 1.2] # where the rig stands for the check (and was zeroed)
    posture_tolerance_rad: 0.05
    can_bitrate: 1000000
    scan_max_id: 16                   # ids 1..16 are asked; only motor_ids may answer
    pulse_torque_nm: 2.5              # each joint: +2.5 N m for 0.1 s, rest, -2.5 N m, rest
    pulse_s: 0.1
    rest_s: 0.4
    max_velocity_rad_s: 2.0
    sensor_rate_hz: 1000.0            # the RDT output rate set on each sensor
    bias_force_n: 0.5
    hold_s: 2.0                       # gravity compensation only, at hold_torque_nm at most
    hold_torque_nm: 3.0
    drift_limit_rad: 0.02
    # the rig's joint friction, which the direction steps' model assumes (the model's here:
    # measure the rig's, docs/devices.md "Real hardware", step 5)
    friction_coulomb_nm: [1.5, 1.5, 1.5, 1.5]
    friction_static_nm: [2.0, 2.0, 2.0, 2.0]
    friction_viscous_nm_s_rad: [0.8, 0.8, 0.8, 0.8]
