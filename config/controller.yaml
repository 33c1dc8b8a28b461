# controller: PD + gravity, PD + friction feed-forward from the observer (`pd_mo`) or the adaptive RBF network (`rbf`); answers every joint state with a command.
# Every parameter at its default, generated from the declarations (make interfaces);
# ros2 run exo_teleop controller --ros-args --params-file config/controller.yaml
/**:
  ros__parameters:
    # bumpless transfer time [s], 0 .. 10; changeable while running
    blend_s: 0.2
    # rclpy executor, run alone: events | single; read at start
    executor: events
    # older feedback -> unused [s], 0.0001 .. 10; changeable while running
    feedback_timeout_s: 0.05
    # pd_mo: the friction feed-forward fades in with the reference's speed, full above this (0: always full) [rad/s], 0 .. 10; read at start
    friction_ff_speed_rad_s: 0.01
    # older friction -> unused [s], 0.0001 .. 10; changeable while running
    friction_timeout_s: 0.05
    # gravity in exo_base; read at start
    gravity_m_s2: [0.0, 0.0, -9.81]
    # the jog's duration; > 0 starts it [s]; changeable while running
    jog_for_s: 0.0
    # the joint to jog (ctl jog); changeable while running
    jog_joint: ''
    # the jog's torque [N m]; changeable while running
    jog_torque_nm: 0.0
    # Kd per joint [N m s/rad]; changeable while running
    kd_nm_s_rad: [20.0, 20.0, 20.0, 20.0]
    # Kp per joint [N m/rad]; changeable while running
    kp_nm_rad: [50.0, 50.0, 50.0, 50.0]
    # controller: zero | pd | pd_mo | rbf; changeable while running
    mode: pd_mo
    # lambda of s = e' + lambda e, >= 0; read at start
    rbf.lambda_per_s: 20.0
    # beta, >= 0; read at start
    rbf.learning_rate: 20.0
    # RBF centres (paper: 50 on hardware), 1 .. 10000; read at start
    rbf.n_centres: 50
    # seed of the centres and W(0); read at start
    rbf.seed: 0
    # projection radius of ||W||_F, >= 1e-06; read at start
    rbf.weight_norm_max_nm: 100.0
    # RBF width b, >= 1e-06; read at start
    rbf.width: 1.2
    # older reference -> unused [s], 0.0001 .. 10; changeable while running
    reference_timeout_s: 0.05
    # output saturation [N m], 0.001 .. 1000; changeable while running
    torque_limit_nm: 20.0
