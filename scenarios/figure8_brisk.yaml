name: figure8_brisk
description: >
  Figure-8 of size 1 m, 4 s per period after a 3 s ramp, yaw following the heading, 16 s: twice
  as fast as the shipped figure-8, with reversing accelerations that tilt the vehicle up to 0.49
  rad while it turns. Measured with the onboard estimator: tilt-estimate error at most 6.9e-7
  rad, tracking 1.29 mm at most, the same as on the true attitude to 1e-8 m, no saturation.
  Thresholds: measured x about 1.5.
duration: 16.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: figure8
  params: {size: 1.0, period: 4.0, ramp: 3.0}
  yaw: {mode: heading}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.002
  position_error_rms_m: 0.0013
  tilt_estimate_error_max_rad: 1.0e-6
  rotor_saturation_fraction: 0.0
