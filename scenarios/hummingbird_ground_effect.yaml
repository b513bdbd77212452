name: hummingbird_ground_effect
description: >
  AscTec Hummingbird in real air near the floor: a 3 s hover with its rotor hubs 0.12 m (1.2 rotor
  radii) above the floor, where the ground effect (Cheeseman & Bennett, per rotor, capped at hub
  heights below half a radius: docs/plant.md, Air) adds 4.5 % to each rotor's thrust, a take-off
  to 1 m, a hold, and a descent (rest-to-rest waypoints) to the floor. Touching down is the
  scenario's end (termination.touchdown: reason touched_down, a pass), measured at t = 13.236 s
  with the CoM at termination.ground_z = 0.05 m. Measured: the low hover sits 4.4 mm high (the
  ground effect is an unmodelled lift of 0.22 N, which the position law's m kp_z tanh(e_z)
  balances at a few mm: kp_z = 89.4 m/s^2, the Hummingbird's derived default, docs/vehicles.md;
  2.6 mm with the paper's printed 160; 0 without air), 6.9e-5 m at most in the 1 m hold (4.2e-5 m
  without air), and the descent runs up to 21.9 mm above its reference as the ground effect grows
  toward the floor. Thresholds: measured x about 1.5; simulated_time_s <= 14 asks for the
  touchdown before the reference reaches the floor.
duration: 16.0
plant:
  vehicle: hummingbird
initial:
  position: [0.0, 0.0, 0.12]
reference:
  type: waypoints
  params:
    points: [[0, 0, 0], [0, 0, 0], [0, 0, 0.88], [0, 0, 0.88], [0, 0, -0.12]]
    times: [0.0, 3.0, 7.0, 9.0, 14.0]
    method: rest_to_rest
termination:
  touchdown: true
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.033
  position_error_rms_m: 0.0059
  simulated_time_s: 14.0
  rotor_saturation_fraction: 0.0
