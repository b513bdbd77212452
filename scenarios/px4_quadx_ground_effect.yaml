name: px4_quadx_ground_effect
description: >
  PX4 SIH quad-x in real air near the floor: a 2 s hover with its rotor hubs 0.152 m (1.2 rotor
  radii of its assumed 10-inch propellers) above the floor, where the ground effect (Cheeseman &
  Bennett, per rotor, capped below half a radius: docs/plant.md, Air) adds 4.5 % to each rotor's
  thrust, a take-off to 1 m, a hold, and a descent (rest-to-rest waypoints) to 0.1 m below the
  floor (the ground effect grows to 33 % at the cap, which the derived position loop balances
  only centimetres above its reference: a reference that stopped at the floor leaves the vehicle
  hovering on the cushion). Touching down is the scenario's end (termination.touchdown: reason
  touched_down, a pass), measured at t = 9.587 s with the CoM at termination.ground_z = 0.05 m,
  59.7 mm above the reference. Measured: 59.7 mm at most, 7.9 mm RMS (1.9 mm and touchdown at
  9.384 s with plant.aerodynamics=off). Thresholds: measured x about 1.5; simulated_time_s <=
  10.5 asks for the touchdown before the reference ends its descent.
duration: 12.0
plant:
  vehicle: px4_quadx
initial:
  position: [0.0, 0.0, 0.152]
reference:
  type: waypoints
  params:
    points: [[0, 0, 0], [0, 0, 0], [0, 0, 0.848], [0, 0, 0.848], [0, 0, -0.252]]
    times: [0.0, 2.0, 5.0, 6.5, 10.5]
    method: rest_to_rest
termination:
  touchdown: true
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.09
  position_error_rms_m: 0.012
  simulated_time_s: 10.5
  rotor_saturation_fraction: 0.0
