name: gusts
description: >
  Gusts while hovering, 15 s: a 2 N one-minus-cosine gust along y over 1 s at t = 2 s, then a
  0.5 Hz sinusoidal gust of 1 N along x from t = 6 s, and a 0.05 N m yaw-torque gust. Probes the
  disturbance rejection of a loop without integral action and its transient. Expect errors of
  about 1 cm (the static gain is about 5 mm per newton) and no saturation.
duration: 15.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
disturbances:
  force:
    - {type: one_minus_cosine, amplitude: [0.0, 2.0, 0.0], start: 2.0, duration: 1.0}
    - {type: gust, amplitude: [1.0, 0.0, 0.0], frequency: 0.5, start: 6.0}
  torque:
    - {type: gust, amplitude: [0.0, 0.0, 0.05], frequency: 0.3, start: 4.0}
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.016
  position_error_max_m_xyz: [0.008, 0.016, 1.0e-4]
  rotor_saturation_fraction: 0.0
