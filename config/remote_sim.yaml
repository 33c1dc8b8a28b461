# remote_sim: A simulated follower robot for tests and demos: a point mass that follows the leader's pose and touches a wall.
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop remote_sim --ros-args --params-file config/remote_sim.yaml
/**:
  ros__parameters:
    # impedance D [N s/m], >= 0; read at start
    damping_n_s_m: 40.0
    # one-way delay, each direction [s], 0 .. 5; changeable while running
    delay_s: 0.0
    # rclpy executor, run alone: events | single; read at start
    executor: events
    # frame of the published wrench; read at start
    frame_id: tool
    # fraction of messages dropped per direction, 0 .. 1; changeable while running
    loss: 0.0
    # point mass [kg], >= 0.001; read at start
    mass_kg: 2.0
    # simulation and publish rate [Hz], 1 .. 5000; read at start
    rate_hz: 500.0
    # dds | zenoh (the link in this process); read at start
    remote: dds
    # refuse unsigned leader samples; read at start
    require_signature: true
    # seed of the loss and the stalls; read at start
    seed: 0
    # how long a stall holds [ms], 0 .. 5000; changeable while running
    stall_ms: 40.0
    # fraction of messages held stall_ms longer, with those after them, per direction, 0 .. 1; changeable while running
    stall_prob: 0.0
    # impedance K [N/m], >= 0; read at start
    stiffness_n_m: 1000.0
    # wall damping [N s/m], >= 0; read at start
    wall_damping_n_s_m: 0.0
    # wall normal, pointing into the wall; read at start
    wall_normal: [0.0, 0.0, 1.0]
    # a point of the wall surface [m]; read at start
    wall_point_m: [0.0, 0.0, 10.0]
    # wall stiffness [N/m], >= 0; read at start
    wall_stiffness_n_m: 2000.0
    # Zenoh JSON5 file (remote: zenoh); read at start
    zenoh_config: ''
    # common name of this end's certificate; read at start
    zenoh_name: follower
    # common name the leader's certificate must have; read at start
    zenoh_peer_name: leader
