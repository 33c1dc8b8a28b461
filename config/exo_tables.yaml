# Paper Tables I-III, as given (the CAD values; not corrected here: see `exo-teleop model --check`).
# Modified D-H (Craig): T(i-1,i) = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i),
# theta_i = q_i + theta_offset_i.
dh:
  alpha_rad: [0.0, 1.5707963267948966, 1.5707963267948966, 0.0]
  a_m: [0.0, 0.0, 0.0, 0.360]
  d_m: [0.0, 0.0, 0.0, 0.149]
  theta_offset_rad: [0.0, -1.5707963267948966, 0.0, -1.5707963267948966]
# Table II: mass and CoG in frame i.
mass_kg: [0.692, 0.729, 0.782, 0.464]
com_m:
  - [-0.022, -0.118, 0.025]
  - [0.0, -0.065, 0.119]
  - [0.195, 0.0, 0.108]
  - [0.014, 0.0, -0.017]
# Table III: inertia about the CoG, frame-i axes, in 1e-3 kg m^2.
inertia_1e-3_kgm2:
  - [[29.0, -0.1, -0.2], [-0.1, 1.6, 1.2], [-0.2, 1.2, 2.2]]
  - [[7.3, 0.0, 0.0], [0.0, 4.2, 2.8], [0.0, 2.8, 3.5]]
  - [[0.3, 0.0, -1.0], [0.0, 19.6, 0.0], [-1.0, 0.0, 19.7]]
  - [[0.2, 0.0, 0.0], [0.0, 0.8, 0.0], [0.0, 0.0, 1.0]]
# Not in the paper: joint limits, home posture, speed and torque limit.
limits:
  q_min_rad: [-1.57, -0.5, -1.57, 0.0]
  q_max_rad: [1.57, 2.0, 1.57, 2.2]
  q_home_rad: [0.0, 0.3, 0.0, 0.6]
  velocity_limit_rad_s: 1.0
  torque_limit_nm: 20.0
# Not in the paper: sensor and handle placement (parent link, xyz in the link frame, m).
frames:
  elbow_ft: {parent: link_3, xyz_m: [0.25, 0.0, 0.0]}
  hand_ft: {parent: link_4, xyz_m: [0.25, 0.0, 0.0]}
  hand: {parent: link_4, xyz_m: [0.30, 0.0, 0.0]}
