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
  sensor read the heading). That was seed 3; over seeds 0..19 the numbers spread by a factor of 2-5
  (the yaw drift is the drawn z bias), so the verdict is over seeds (see the thresholds).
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
# Judged over seeds 0..9 (the recording and the top-level metrics are seed 3's). Numbers from seeds
# 0..19 of this file (2026-12-20, the per-seed values are in the table of
#   python -m quadmj.run scenarios/gyro_noise_bias.yaml --set statistics.seeds=20 --no-record):
# each seed: 1.5 x the worst of the 20 seeds; statistics: 1.5 x their median / p95 over the 20;
# success_rate: the Wilson 95 % lower bound of 20/20, rounded down.
thresholds:
  position_error_max_m: 0.0013                       # worst seed 0.84 mm
  attitude_error_max_rad_rpy: [0.013, 0.0097, 0.14]  # worst 8.7, 6.4, 93 mrad
  yaw_drift_rate_rad_s: 0.014                        # worst 9.3e-3 rad/s
statistics:
  seeds: 10
  success_rate: 0.8
  thresholds:
    position_error_max_m: {median: 0.00088, p95: 0.0011}   # 0.59, 0.76 mm
    attitude_error_max_rad_rpy: {median: [0.0047, 0.0053, 0.037]}   # 3.1, 3.5, 25 mrad
    yaw_drift_rate_rad_s: {median: 0.0037}                 # 2.5e-3 rad/s
