name: wind_tilt
description: >
  Steady wind of (2, 1, 0) N from t = 1 s, hovering, 15 s: the vehicle must hold a tilt of
  atan(2.24 N / (m g)) = 0.19 rad for good, and its accelerometer then reads (T/m) e3 + R^T F/m,
  not gravity along body z. Measured with the onboard estimator: the steady position offset is
  (10.69, 5.35) mm, where kp tanh(e) balances the force (atanh(F/(m kp)) per axis), equal to the
  true-attitude run to 1e-12 m; the steady tilt-estimate error (last 2 s) is 1e-10 rad, 2.7e-6
  rad at most during the onset. Thresholds: measured x about 1.5 (the offset: +5 %).
duration: 15.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
disturbances:
  force:
    - {type: step, value: [2.0, 1.0, 0.0], time: 1.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.023
  position_error_final_m: 0.0126
  tilt_estimate_error_max_rad: 4.0e-6
