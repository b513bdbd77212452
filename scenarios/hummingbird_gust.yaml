name: hummingbird_gust
description: >
  AscTec Hummingbird hovering in still air hit by a discrete 1-cos gust of 6 m/s along x and 2 m/s
  along y, 2 s long, from t = 3 s, 12 s. Measured: position error 20.8 mm at most (during the
  gust), 1.7e-5 m at the end (9.6e-6 m with the paper's printed gains; the Hummingbird's derived
  defaults run its yaw loop at 0.60 and its vertical loop at 0.75 of them: docs/vehicles.md), tilt
  0.34 rad at most, no saturation, tilt-estimate error 9.1e-6 rad at most. Thresholds: measured x
  about 1.5.
duration: 12.0
plant:
  vehicle: hummingbird
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
disturbances:
  wind:
    - {type: one_minus_cosine, amplitude: [6.0, 2.0, 0.0], start: 3.0, duration: 2.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.031
  position_error_final_m: 2.6e-5
  tilt_estimate_error_max_rad: 1.4e-5
  rotor_saturation_fraction: 0.0
