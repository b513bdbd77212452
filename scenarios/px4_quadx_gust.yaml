name: px4_quadx_gust
description: >
  PX4 SIH quad-x hovering in still air hit by a discrete 1-cos gust of 6 m/s along x and 2 m/s
  along y, 2 s long, from t = 3 s, 10 s; the wind acts only through the frame drag (0.4 N at the
  gust's peak). Measured: position error 40.6 mm at most, 5.8e-5 m at the end, tilt 0.057 rad at
  most, no saturation, tilt-estimate error 1.1e-7 rad at most. Thresholds: measured x about 1.5.
duration: 10.0
plant:
  vehicle: px4_quadx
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
  position_error_max_m: 0.061
  position_error_final_m: 8.8e-5
  tilt_estimate_error_max_rad: 1.7e-7
  rotor_saturation_fraction: 0.0
