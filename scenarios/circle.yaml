name: circle
description: >
  Horizontal circle of radius 1 m, 8 s per revolution (0.79 m/s, 0.62 m/s^2 centripetal) after a
  2 s minimum-jerk spin-up, constant yaw, 20 s. Probes x/y tracking with a persistent
  acceleration feed-forward: the position loop must turn the reference acceleration into tilt
  through the command filters, and any lag there shows up as a radial error. With the paper's
  gains expect about 0.14 mm at most and no saturation.
duration: 20.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: circle
  params: {radius: 1.0, period: 8.0, ramp: 2.0}
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.0002
  position_error_rms_m: 7.0e-5
  rotor_saturation_fraction: 0.0
