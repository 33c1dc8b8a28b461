# momentum_observer defaults (ros2 run exo_teleop momentum_observer --ros-args --params-file this)
/**:
  ros__parameters:
    gain_per_s: [15.0, 15.0, 15.0, 15.0]      # K_I (Table IV)
    armature_kgm2: [0.05, 0.05, 0.05, 0.05]   # reflected actuator inertia added to M
    gravity_m_s2: [0.0, 0.0, -9.81]
    coriolis: true
    wrench_timeout_s: 0.05
    max_gap_s: 0.1
