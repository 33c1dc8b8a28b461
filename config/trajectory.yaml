# trajectory defaults (the tracking study's circle)
/**:
  ros__parameters:
    radius_m: 0.05
    period_s: 4.0
    ramp_s: 1.0
    q_home_rad: [0.0, 0.3, 0.0, 0.6]
    approach_s: 2.0
