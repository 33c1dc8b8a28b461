# trajectory: The tracking study's circle as a joint reference (the paper's Fig. 8).
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop trajectory --ros-args --params-file config/trajectory.yaml
/**:
  ros__parameters:
    # move from the start posture to the circle [s], >= 0; read at start
    approach_s: 2.0
    # rclpy executor, run alone: events | single; read at start
    executor: events
    # circle period [s], >= 0.1; read at start
    period_s: 4.0
    # posture at the circle centre [rad]; read at start
    q_home_rad: [0.0, 0.3, 0.0, 0.6]
    # circle radius [m], 0 .. 0.3; read at start
    radius_m: 0.05
    # radius ramp-in time [s], >= 0; read at start
    ramp_s: 1.0
