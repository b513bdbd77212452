name: yaw_drift_120s
description: >
  Hover for 120 s with a constant gyro bias (0.005 rad/s per axis, 1 sigma; with seed 2 the z
  component is -2.45e-3 rad/s) and otherwise ideal sensors. Yaw is not observable from position,
  accelerometer and gyro in hover: the heading estimate drifts at the z bias while roll and
  pitch biases are learned. Measured: yaw drift rate 2.446e-3 rad/s (0.29 rad after 120 s) = |b_z|
  to 1e-9; the z-bias estimate stays 0 (left alone: not observable); the tilt estimate is off by
  3.5 mrad at most, while the x/y biases are learned; the position error is 0.27 mm at most. The
  vehicle's true heading drifts with the estimate. That was seed 2; how large the drift and the
  errors are depends on the drawn biases, so the verdict is over seeds (see the thresholds).
duration: 120.0
seed: 2
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
sensors:
  gyro: {bias_initial_std: 0.005}
controller:
  name: hierarchical_blf
# Judged over seeds 0..2 (the recording and the top-level metrics are seed 2's; 3 seeds of 120 s
# are what the CI can afford). Numbers from seeds 0..7 of this file (2026-12-20, the per-seed
# values are in the table of
#   python -m quadmj.run scenarios/yaw_drift_120s.yaml --set statistics.seeds=8 --no-record):
# each seed: 1.5 x the worst of the 8 seeds, except the yaw drift, which is |b_z| (b_z normal,
# sigma 0.005 rad/s): 3 sigma; statistics: 1.5 x their median over the 8; success_rate: the Wilson
# 95 % lower bound of 8/8, rounded down (2 of 3 seeds).
thresholds:
  position_error_max_m: 0.0006          # worst seed 0.41 mm
  tilt_estimate_error_max_rad: 0.0081   # worst 5.4 mrad
  yaw_drift_rate_rad_s: 0.015           # 3 sigma of |b_z|; seeds 0..7: 8e-5-3.7e-3 rad/s
statistics:
  seeds: 3
  success_rate: 0.6
  thresholds:
    position_error_max_m: {median: 0.00038}     # 0.25 mm
    tilt_estimate_error_max_rad: {median: 0.0052}   # 3.4 mrad
