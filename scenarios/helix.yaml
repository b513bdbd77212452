name: helix
description: >
  Helix: a 1 m circle every 8 s climbing at 0.1 m/s after a 2 s smooth start, 20 s. Adds a
  steady vertical velocity to the circle; the z loop has no integral action but the climb needs
  only feed-forward. Expect about 0.14 mm at most, as on the circle.
duration: 20.0
initial:
  position: [0.0, 0.0, 1.0]
reference:
  type: helix
  params: {radius: 1.0, period: 8.0, ramp: 2.0, climb_rate: 0.1}
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.0002
  position_error_rms_m: 7.0e-5
  rotor_saturation_fraction: 0.0
