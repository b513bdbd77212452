name: hummingbird_ground_effect
description: >
  AscTec Hummingbird descending from 1 m to a hover with its rotor hubs 0.12 m (1.2 rotor radii)
  above the floor, holding there, and taking off again to 1 m (rest-to-rest waypoints), 16 s:
  the ground effect adds 4.5 % to each rotor's thrust at the low hover (Cheeseman & Bennett).
  Measured: the low hover sits 2.6 mm high (position error 2.64 mm at most; the ground effect
  is an unmodelled lift of 4.5 % of m g = 0.22 N, which the position law's kp tanh(e_z) balances
  at a few mm), 25 um without air; back at 1 m the error is 3.8e-5 m. No floor contact
  (termination.ground_z 0.05 m stays armed: the low hover keeps the collision box 8.5 cm above
  the floor). Thresholds: measured x about 1.5.
duration: 16.0
plant:
  vehicle: hummingbird
initial:
  position: [0.0, 0.0, 1.0]
reference:
  type: waypoints
  params:
    points: [[0, 0, 0], [0, 0, 0], [0, 0, -0.88], [0, 0, -0.88], [0, 0, 0]]
    times: [0.0, 2.0, 6.0, 10.0, 14.0]
    method: rest_to_rest
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.004
  position_error_final_m: 6.0e-5
  rotor_saturation_fraction: 0.0
