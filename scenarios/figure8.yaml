name: figure8
description: >
  Figure-8 (lemniscate of Gerono, 1 m by 0.5 m half-extents, 8 s per loop) after a 2 s smooth
  start, yaw following the heading, 20 s. Both horizontal axes and the yaw are excited at once,
  with reversing accelerations. Expect about 0.3 mm at most with the paper's gains, no saturation.
duration: 20.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: figure8
  params: {size: 1.0, period: 8.0, ramp: 2.0}
  yaw: {mode: heading}
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.0004
  position_error_rms_m: 0.0002
  attitude_error_max_rad_rpy: [1.0e-4, 1.0e-4, 0.0011]
  rotor_saturation_fraction: 0.0
