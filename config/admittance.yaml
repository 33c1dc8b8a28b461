# admittance defaults (eq. 6)
/**:
  ros__parameters:
    inertia_kgm2: [0.2, 0.2, 0.2, 0.2]
    damping_nm_s_rad: [1.0, 1.0, 1.0, 1.0]
    stiffness_nm_rad: [0.0, 0.0, 0.0, 0.0]    # 0: free transparency mode
    anchor_rad: [0.0, 0.3, 0.0, 0.6]          # used when anchor_at_enable is false
    anchor_at_enable: true
    enable_on_start: true
