name: crazyflie_gust
description: >
  Crazyflie 2.x hovering in still air hit by a discrete 1-cos gust of 4 m/s along x and 1.5 m/s
  along y, 2 s long, from t = 3 s, 10 s; the wind acts only through the rotor drag and induced
  inflow (assets/crazyflie.xml). Measured: position error 222 mm at most (the peak H force, 30 mN
  over the four rotors, is 1.1 m/s^2 on 27 g, against the derived gains' slow position loop), 1.06e-5 m at
  the end, tilt 0.15 rad at most, no saturation, tilt-estimate error 5.1e-7 rad at most.
  Thresholds: measured x about 1.5.
duration: 10.0
plant:
  vehicle: crazyflie
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
disturbances:
  wind:
    - {type: one_minus_cosine, amplitude: [4.0, 1.5, 0.0], start: 3.0, duration: 2.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.33
  position_error_final_m: 1.6e-5
  tilt_estimate_error_max_rad: 7.6e-7
  rotor_saturation_fraction: 0.0
