# controller defaults
/**:
  ros__parameters:
    mode: pd_mo                               # zero | pd | pd_mo | rbf
    kp_nm_rad: [50.0, 50.0, 50.0, 50.0]       # Table IV
    kd_nm_s_rad: [20.0, 20.0, 20.0, 20.0]     # Table IV
    torque_limit_nm: 20.0
    gravity_m_s2: [0.0, 0.0, -9.81]
    rbf.n_centres: 50                         # paper: 50 on hardware
    rbf.width: 1.2
    rbf.lambda_per_s: 20.0
    rbf.learning_rate: 20.0
    rbf.seed: 0
    rbf.weight_norm_max_nm: 100.0
    blend_s: 0.2
    reference_timeout_s: 0.05
    friction_timeout_s: 0.05
    feedback_timeout_s: 0.05
