# teleop_bridge: The teleoperation bridge: the operator's hand out to the remote robot, its contact wrench back as joint torque (passivity-controlled).
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop teleop_bridge --ros-args --params-file config/teleop_bridge.yaml
/**:
  ros__parameters:
    # engage the clutch at the first sample; read at start
    clutch_on_start: true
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
    # remote joint names, in exo chain order; read at start
    remote_joints: [shoulder_1, shoulder_2, shoulder_3, elbow]
    # remote motion per hand motion, 0.001 .. 100; read at start
    workspace_scale: 1.0
