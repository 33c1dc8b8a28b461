# teleop_bridge: The teleoperation bridge: the operator's hand out to the remote robot, its contact wrench back as joint torque (passivity-controlled).
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop teleop_bridge --ros-args --params-file config/teleop_bridge.yaml
/**:
  ros__parameters:
    # engage the clutch at the first sample; read at start
    clutch_on_start: true
    # rclpy executor, run alone: events | single; read at start
    executor: events
    # fade out on link loss [s], >= 0.001; read at start
    fade_down_s: 0.05
    # fade back in [s], >= 0.001; read at start
    fade_up_s: 0.5
    # per joint [N m], 0 .. 20; changeable while running
    feedback_torque_limit_nm: 5.0
    # frame_id the follower wrench must have; read at start
    follower_frame_id: tool
    # exo_base <- follower tool frame (roll pitch yaw); read at start
    follower_rotation_rpy: [0.0, 0.0, 0.0]
    # felt force per contact force, 0 .. 10; changeable while running
    force_scale: 0.5
    # per joint [rad]; read at start
    joint_offset_rad: [0.0, 0.0, 0.0, 0.0]
    # per joint; read at start
    joint_scale: [1.0, 1.0, 1.0, 1.0]
    # +1 / -1 per joint; read at start
    joint_sign: [1.0, 1.0, 1.0, 1.0]
    # rate of /teleop/leader/* to the remote robot, by the joint states' stamps (0 = every joint state) [Hz], 0 .. 10000; changeable while running
    leader_rate_hz: 250.0
    # SCHED_FIFO of the link process, which relays the haptic feedback (below the loop and the emulated devices; 0 = normal), 0 .. 98; read at start
    link_priority: 30
    # older follower data -> link lost [s], >= 0.001; changeable while running
    link_timeout_s: 0.1
    # PC damping cap [N s/m], >= 0.001; read at start
    max_damping: 200.0
    # felt moment per contact moment, 0 .. 10; changeable while running
    moment_scale: 0.0
    # one-port PO/PC on the feedback; changeable while running
    passivity: true
    # remote side: link | zenoh | graph; read at start
    remote: link
    # SUBNET (another host) | LOCALHOST (a follower simulated here) (remote: link); read at start
    remote_discovery_range: SUBNET
    # ROS domain of the remote robot (remote: link), 0 .. 232; read at start
    remote_domain_id: 0
    # IPv4 address of the interface the link uses ("" = every one; remote: link); read at start
    remote_interface: ''
    # remote joint names, in exo chain order; read at start
    remote_joints: [shoulder_1, shoulder_2, shoulder_3, elbow]
    # remote hosts to discover by unicast, ";"-separated IPv4 (remote: link); read at start
    remote_static_peers: ''
    # refuse follower samples not signed by the follower's certificate (false: a robot behind the standard zenoh-bridge-ros2dds; the router ACL is then the only guard; remote: zenoh); read at start
    require_signature: true
    # remote motion per hand motion, 0.001 .. 100; read at start
    workspace_scale: 1.0
    # Zenoh JSON5 file of the link (remote: zenoh): endpoints, TLS files; read at start
    zenoh_config: ''
    # common name of this end's certificate (remote: zenoh); read at start
    zenoh_name: leader
    # common name the follower's certificate must have (remote: zenoh); read at start
    zenoh_peer_name: follower
