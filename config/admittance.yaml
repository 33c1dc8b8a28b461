# admittance: The admittance reference generator (paper eq. 6): the human's joint torque in, a compliant joint reference out, while enabled.
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop admittance --ros-args --params-file config/admittance.yaml
/**:
  ros__parameters:
    # q_0 = the posture at ~/enable; changeable while running
    anchor_at_enable: true
    # anchor posture q_0 [rad] (when not anchor_at_enable); changeable while running
    anchor_rad: [0.0, 0.3, 0.0, 0.6]
    # damping_nm_s_rad per joint (eq. 6); changeable while running
    damping_nm_s_rad: [1.0, 1.0, 1.0, 1.0]
    # enable at the first joint state; read at start
    enable_on_start: true
    # rclpy executor, run alone: events | single; read at start
    executor: events
    # inertia_kgm2 per joint (eq. 6); changeable while running
    inertia_kgm2: [0.2, 0.2, 0.2, 0.2]
    # stiffness_nm_rad per joint (eq. 6); changeable while running
    stiffness_nm_rad: [0.0, 0.0, 0.0, 0.0]
