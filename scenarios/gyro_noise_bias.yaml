name: gyro_noise_bias
description: >
  Gyro with 0.01 rad/s white noise, a 0.005 rad/s initial bias per axis and a 1e-4 rad/s/sqrt(s)
  bias walk on a hover with a 1 m x step (10 s). The rate loop feeds the gyro through K_e = 7
  N m s, so noise shows in the rotor speeds. The attitude is the onboard estimate (there is no
  attitude sensor any more; this scenario used to add 1 mrad of attitude-sensor noise): the
  roll/pitch biases are learned within a few seconds, the z bias is not (not observable in
  flight) and the heading drifts at it. Measured: 0.54 mm at most; roll and pitch errors 2.2 and
  1.5 mrad at most (the bias before it is learned: tilt-estimate error 1.8 mrad at most); the yaw
  error grows to 18 mrad with the drift of 1.84e-3 rad/s (it was 1.7 mrad when a noisy attitude
  sensor read the heading). Thresholds: measured x about 1.5.
duration: 10.0
seed: 3
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: min_jerk_step
  params: {end: [1.0, 0.0, 0.0], t0: 1.0, duration: 2.0}
sensors:
  gyro: {noise_std: 0.01, bias_initial_std: 0.005, bias_walk_std: 1.0e-4}
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.00075
  attitude_error_max_rad_rpy: [0.0033, 0.0023, 0.027]
  yaw_drift_rate_rad_s: 0.0028
