# Example overrides for `exo-teleop sim SCENARIO --config config/sim.yaml` (keys of SimConfig;
# every field not given keeps its default). These are the simulation study's defaults (docs/simulation.md).
dt_s: 0.001
duration_s: 20.0
seed: 0
switch_off_s: 10.0
plant:
  model: {armature_kgm2: [0.05, 0.05, 0.05, 0.05], gravity_m_s2: [0.0, 0.0, -9.81]}
  friction: {coulomb_nm: 1.5, static_nm: 2.0, stribeck_velocity_rad_s: 0.05, viscous_nm_s_rad: 0.8}
  cuff_stiffness_n_m: 2000.0
  cuff_damping_n_s_m: 20.0
  cuff_free_length_m: 0.05
  coriolis: true
arm: {shoulder_offset_m: [0.0, 0.0, 0.05], amplitude_rad: [0.3, 0.25, 0.3, 0.4], period_s: 4.0}
circle: {radius_m: 0.05, period_s: 4.0, ramp_s: 1.0}
pd: {kp_nm_rad: 50.0, kd_nm_s_rad: 20.0, torque_limit_nm: 20.0}
rbf: {n_centres: 100, width: 1.2, lam_per_s: 20.0, learning_rate: 20.0}
observer: {gain_per_s: 15.0}
admittance: {inertia_kgm2: 0.2, damping_nm_s_rad: 1.0, stiffness_nm_rad: 0.0}
