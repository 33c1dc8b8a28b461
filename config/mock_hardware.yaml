# mock_hardware: Test equipment: the plant behind emulated MIT motors (socketcand or virtual CAN) and RDT sensors, and the truth the tests compare with.
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop mock_hardware --ros-args --params-file config/mock_hardware.yaml
/**:
  ros__parameters:
    # CAN channel name; read at start
    can_channel: can0
    # virtual (same process) or socketcand (TCP 127.0.0.1); read at start
    can_interface: socketcand
    # counts per N, >= 1; read at start
    counts_per_force: 1000000.0
    # counts per N m, >= 1; read at start
    counts_per_torque: 1000000.0
    # per motor +1 / -1; read at start
    direction: [1, 1, 1, 1]
    # UDP port of sensor elbow on 127.0.0.1, 0 .. 65535; read at start
    elbow.port: 49152
    # rclpy executor, run alone: events | single; read at start
    executor: single
    # error code 1..6 (see devices.mit.ERROR_CODES), 1 .. 6; changeable while running
    fault_error_code: 1
    # CAN id of a motor that reports fault_error_code; changeable while running
    fault_error_motor: 0
    # also send malformed frames and packets; changeable while running
    fault_garbage: false
    # sensor that reports saturation (empty none); changeable while running
    fault_sensor_saturate: ''
    # sensor that stops sending (empty none); changeable while running
    fault_sensor_stall: ''
    # CAN id of a motor that stops answering (0 none); changeable while running
    fault_silent_motor: 0
    # the joints' Coulomb, static and viscous friction as a multiple of the model's (core/friction.py): a rig whose cables run easier or stiffer, 0 .. 10; read at start
    friction_scale: 1.0
    # RDT stream rate [Hz], 1 .. 7000; read at start
    ft_rate_hz: 1000.0
    # UDP port of sensor hand on 127.0.0.1, 0 .. 65535; read at start
    hand.port: 49153
    # joints (1-4) whose motor is mounted the other way round: torque and encoder reversed ([0] none); read at start
    invert_motor: [0]
    # stepped by the real-time loop (simulated time), no threads; read at start
    lockstep: false
    # sensor that is not there: no RDT answer (empty none); read at start
    missing_sensor: ''
    # emulated firmware CAN timeout: no command frame this long -> no torque (0 = off: a deaf motor) [s], 0 .. 10; read at start
    motor_can_timeout_s: 0.1
    # CAN id per joint; read at start
    motor_ids: [1, 2, 3, 4]
    # posture the plant starts in, at rest [rad]; read at start
    q0_rad: [0.0, 0.3, 0.0, 0.6]
    # plant step rate [Hz], 10 .. 5000; read at start
    rate_hz: 1000.0
    # RDT transport: udp | inprocess; read at start
    rdt_transport: udp
    # human arm: idle, sinusoid, circle, random_smooth, detached; read at start
    scenario: idle
    # seed of random_smooth; read at start
    seed: 0
    # RDT stream rate per sensor, in `sensors` order ([0.0]: every sensor at ft_rate_hz) [Hz]; read at start
    sensor_rate_hz: [0.0]
    # emulated F/T sensors; read at start
    sensors: [elbow, hand]
    # socketcand server port on 127.0.0.1 (0 = any), 0 .. 65535; read at start
    socketcand_port: 29536
    # two CAN ids whose motors sit on each other's joints ([0, 0] none); read at start
    swap_motor_ids: [0, 0]
    # SCHED_FIFO priority of the emulated devices' threads (plant, CAN replies), as hardware is not preempted by the host; 0 = normal scheduling, 0 .. 99; read at start
    thread_priority: 60
    # per motor joint / motor pulley; read at start
    transmission_ratio: [1.0, 1.0, 1.0, 1.0]
    # ground-truth publish rate [Hz], 1 .. 1000; read at start
    truth_rate_hz: 100.0
    # per motor joint angle at motor zero; read at start
    zero_offset_rad: [0.0, 0.0, 0.0, 0.0]
