name: yaw_drift_120s
description: >
  Hover for 120 s with a constant gyro bias (0.005 rad/s per axis, 1 sigma; with seed 2 the z
  component is -2.45e-3 rad/s) and otherwise ideal sensors. Yaw is not observable from position,
  accelerometer and gyro in hover: the heading estimate drifts at the z bias while roll and
  pitch biases are learned. Measured: yaw drift rate 2.446e-3 rad/s (0.29 rad after 120 s) = |b_z|
  to 1e-9; the z-bias estimate stays 0 (left alone: not observable); the tilt estimate is off by
  3.5 mrad at most, while the x/y biases are learned; the position error is 0.27 mm at most. The
  vehicle's true heading drifts with the estimate. Thresholds: measured x about 1.5.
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
thresholds:
  position_error_max_m: 0.0004
  tilt_estimate_error_max_rad: 0.0053
  yaw_drift_rate_rad_s: 0.0037
