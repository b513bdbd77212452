name: imu_mems
description: >
  A MEMS-grade IMU on a 1 m x step at t = 5 s (20 s): gyro white noise 0.005 rad/s per 1 kHz
  sample (1.6e-4 rad/s/sqrt(Hz)), initial bias 0.01 rad/s per axis (1 sigma), bias walk
  1e-4 rad/s/sqrt(s); accelerometer noise 0.03 m/s^2 per sample, initial bias 0.02 m/s^2, walk
  1e-3 m/s^2/sqrt(s). Measured with the onboard estimator: the roll/pitch gyro biases are learned
  (final error 7e-5 rad/s), the z bias is not (unobservable in flight) and the yaw drifts at
  9.9e-3 rad/s (0.2 rad in 20 s); the tilt estimate is off by at most 15 mrad (the bias before
  it is learned, then the accelerometer bias, which is a tilt to the estimator) and the vehicle
  flies that tilt: 1.07 mm at most, against 0.68 mm on the true attitude (1.6x). That was seed 5;
  over seeds 0..19 the position error spans 0.48-1.6 mm and the yaw drift 1e-3-2.1e-2 rad/s, so
  the verdict is over seeds (see the thresholds).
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
# Judged over seeds 0..9 (the recording and the top-level metrics are seed 5's). Numbers from seeds
# 0..19 of this file (2026-12-20, the per-seed values are in the table of
#   python -m quadmj.run scenarios/imu_mems.yaml --set statistics.seeds=20 --no-record):
# each seed: 1.5 x the worst of the 20 seeds; statistics: 1.5 x their median / p95 over the 20;
# success_rate: the Wilson 95 % lower bound of 20/20, rounded down.
thresholds:
  position_error_max_m: 0.0025          # worst seed 1.63 mm
  position_error_rms_m: 0.00075         # worst 0.49 mm
  tilt_estimate_error_max_rad: 0.029    # worst 19 mrad
  yaw_drift_rate_rad_s: 0.031           # worst 2.1e-2 rad/s
  rotor_saturation_fraction: 0.0
statistics:
  seeds: 10
  success_rate: 0.8
  thresholds:
    position_error_max_m: {median: 0.0015, p95: 0.0021}    # 0.98, 1.37 mm
    position_error_rms_m: {median: 0.0005}                 # 0.33 mm
    tilt_estimate_error_max_rad: {median: 0.019}           # 12 mrad
