# rt_loop: The real-time loop process's own node: pacing, the declared cycle, the broadcaster for outside subscribers, the loop's timing on /diagnostics.
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop rt_loop --ros-args --params-file config/rt_loop.yaml
/**:
  ros__parameters:
    # node:/topic inputs taken only after the chain, at the write stage; read at start
    at_write: ['motor_driver:/exo/command']
    # composed topics leave through the broadcaster process (off: the loop publishes to DDS itself while someone listens); read at start
    broadcast: true
    # SCHED_FIFO of the broadcaster process (0 = normal), 0 .. 98; read at start
    broadcast_priority: 31
    # the composed nodes in the order each cycle runs them; read at start
    chain: [mock_hardware, motor_driver, ft_sensor, momentum_observer, admittance, trajectory, controller, teleop_bridge, recorder]
    # CPUs of the loop thread ([-1] = any); read at start
    cpu_affinity: [-1]
    # gc.freeze() when the loop starts; read at start
    freeze_gc: true
    # topics that go out at every message; read at start
    outside_full_rate: ['']
    # messages per second per publisher for subscribers outside (0 = every message), 0 .. 10000; read at start
    outside_rate_hz: 50.0
    # node:/topic inputs taken from a node later in the chain: the previous cycle's; read at start
    previous_cycle: ['controller:/teleop/feedback_torque']
    # loop rate [Hz], 1 .. 5000; read at start
    rate_hz: 1000.0
    # SCHED_FIFO priority of the loop thread, 0 = normal, 0 .. 99; read at start
    thread_priority: 0
