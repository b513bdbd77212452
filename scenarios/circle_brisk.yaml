name: circle_brisk
description: >
  Horizontal circle of radius 1 m, 3.2 s per revolution (1.96 m/s, 3.85 m/s^2 centripetal, a
  lean of 0.37 rad) after a 3 s spin-up, constant yaw, 16 s: four times the shipped circle's
  acceleration. A filter that took the accelerometer for gravity would pull its tilt 0.37 rad
  toward level here (CONTROL_SPEC 12). Measured with the onboard estimator: tilt-estimate error
  at most 2.4e-7 rad, tracking 0.68 mm at most, the same as on the true attitude to 1e-8 m, no
  saturation. Thresholds: measured x about 1.5.
duration: 16.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: circle
  params: {radius: 1.0, period: 3.2, ramp: 3.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.001
  position_error_rms_m: 0.0009
  tilt_estimate_error_max_rad: 4.0e-7
  rotor_saturation_fraction: 0.0
