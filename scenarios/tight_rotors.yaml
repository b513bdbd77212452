name: tight_rotors
description: >
  Rotor speed limited to 637.7 rad/s, a thrust-to-weight ratio of 2 (the default 1000 rad/s gives
  4.9), on the 0.2 rad initial roll (10 s); the controller is told the limits (controller_model:
  actual) so its allocation keeps thrust before tilt before yaw. Halves the collective headroom the
  saturated recovery leans on. Measured: it recovers much like roll_0p2 (12.8 mm peak in y) but
  with the rotors at a limit twice as often (7 % of the time).
duration: 10.0
initial:
  position: [0.0, 0.0, 2.0]
  attitude: [0.2, 0.0, 0.0]
reference:
  type: hover
plant:
  rotor_speed_max: 637.7
  controller_model: actual
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.019
  rotor_saturation_fraction: 0.1
  barrier_margin_min: 0.65
