name: imu_mems
description: >
  A MEMS-grade IMU on a 1 m x step at t = 5 s (20 s): gyro white noise 0.005 rad/s per 1 kHz
  sample (1.6e-4 rad/s/sqrt(Hz)), initial bias 0.01 rad/s per axis (1 sigma), bias walk
  1e-4 rad/s/sqrt(s); accelerometer noise 0.03 m/s^2 per sample, initial bias 0.02 m/s^2, walk
  1e-3 m/s^2/sqrt(s). Measured with the onboard estimator: the roll/pitch gyro biases are learned
  (final error 7e-5 rad/s), the z bias is not (unobservable in flight) and the yaw drifts at
  9.9e-3 rad/s (0.2 rad in 20 s); the tilt estimate is off by at most 15 mrad (the bias before
  it is learned, then the accelerometer bias, which is a tilt to the estimator) and the vehicle
  flies that tilt: 1.07 mm at most, against 0.68 mm on the true attitude (1.6x). Thresholds:
  measured x about 1.5.
duration: 20.0
seed: 5
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: min_jerk_step
  params: {end: [1.0, 0.0, 0.0], t0: 5.0, duration: 2.0}
sensors:
  gyro: {noise_std: 0.005, bias_initial_std: 0.01, bias_walk_std: 1.0e-4}
  accelerometer: {noise_std: 0.03, bias_initial_std: 0.02, bias_walk_std: 1.0e-3}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.0016
  position_error_rms_m: 0.0006
  tilt_estimate_error_max_rad: 0.023
  yaw_drift_rate_rad_s: 0.015
  rotor_saturation_fraction: 0.0
