name: figure8
description: >
  Figure-8 (lemniscate of Gerono, 1 m by 0.5 m half-extents, 8 s per loop) after a 2 s smooth
  start, yaw following the heading, 20 s. Both horizontal axes and the yaw are excited at once,
  with reversing accelerations. Expect millimetre errors with the paper's gains.
duration: 20.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: figure8
  params: {size: 1.0, period: 8.0, ramp: 2.0}
  yaw: {mode: heading}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.02
