# momentum_observer: The generalized-momentum observer (paper eq. 2-4): the disturbance, the human's torque from the sensors, and the friction estimate.
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop momentum_observer --ros-args --params-file config/momentum_observer.yaml
/**:
  ros__parameters:
    # reflected actuator inertia added to M [kg m^2]; read at start
    armature_kgm2: [0.05, 0.05, 0.05, 0.05]
    # use C^T q' (else zero); read at start
    coriolis: true
    # rclpy executor, run alone: events | single; read at start
    executor: events
    # K_I per joint [1/s] (Table IV); read at start
    gain_per_s: [15.0, 15.0, 15.0, 15.0]
    # gravity in exo_base; read at start
    gravity_m_s2: [0.0, 0.0, -9.81]
    # joint-state gap that restarts the observer [s], >= 0.0001; changeable while running
    max_gap_s: 0.1
    # older wrench -> stale [s], >= 0.0001; changeable while running
    wrench_timeout_s: 0.05
