name: misalignment
description: >
  Hover with the estimate started misaligned by 0.05 rad roll, -0.05 rad pitch and 0.2 rad yaw
  (15 s). The vehicle first flies the wrong tilt; the position shows it, the estimator corrects
  it (TMO bandwidth 10 rad/s, tilt/bias loop about 1.3 s with some overshoot,
  docs/estimation.md). Measured: the tilt-estimate error peaks at 71 mrad (overshoot of the
  coupled loop), is below 2e-6 rad over the last 2 s, and the position error peaks at 3.3 mm and
  ends at 1e-7 m. The 0.2 rad heading error stays (no heading reference in hover; yaw drift
  1.8e-5 rad/s). Thresholds: measured x about 1.5.
duration: 15.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
estimator:
  misalignment: [0.05, -0.05, 0.2]
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.005
  position_error_final_m: 1.0e-5
  tilt_estimate_error_max_rad: 0.11
  attitude_estimate_error_max_rad_rpy: [0.08, 0.08, 0.21]
