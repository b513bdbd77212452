name: crazyflie_ground_effect
description: >
  Crazyflie 2.x in real air near the floor: a 2 s hover with its rotor hubs 0.03 m (1.33 rotor
  radii) above the floor, where the ground effect (Cheeseman & Bennett, per rotor, capped below
  half a radius: docs/plant.md, Air) adds 3.6 % to each rotor's thrust, a take-off to 0.53 m, a
  hold, and a descent (rest-to-rest waypoints) to 0.1 m below the floor: the ground effect grows
  to 33 % at the cap, which the derived position loop balances only centimetres above its
  reference, so a reference that stopped at the floor would leave the vehicle hovering on the
  cushion (measured: it does not land in 12 s). Touching down is the scenario's end
  (termination.touchdown, with termination.ground_z 0.01 m for the 30 g airframe; reason
  touched_down, a pass), measured at t = 9.328 s, 12.8 mm above the reference. Measured: 12.8 mm
  at most, 2.9 mm RMS (1.6 mm and touchdown at 9.264 s with plant.aerodynamics=off).
  Thresholds: measured x about 1.5; simulated_time_s <= 10.5 asks for the touchdown before the
  reference ends its descent.
duration: 12.0
plant:
  vehicle: crazyflie
initial:
  position: [0.0, 0.0, 0.03]
reference:
  type: waypoints
  params:
    points: [[0, 0, 0], [0, 0, 0], [0, 0, 0.5], [0, 0, 0.5], [0, 0, -0.13]]
    times: [0.0, 2.0, 5.0, 6.5, 10.5]
    method: rest_to_rest
termination:
  touchdown: true
  ground_z: 0.01
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.0195
  position_error_rms_m: 0.0044
  simulated_time_s: 10.5
  rotor_saturation_fraction: 0.0
