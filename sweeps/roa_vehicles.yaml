name: roa_vehicles
description: >
  Region of attraction of the paper's controller (hierarchical_blf) on each bundled real
  airframe, with that vehicle's default gains (the printed gains time-scaled to its motor lag,
  angular authority and thrust headroom: docs/vehicles.md), its own rotor limits and its own air:
  the map of roa.yaml (initial roll x pitch, paper vs bounded-level x/y form) per vehicle, on a
  0.1 rad grid up to 0.8 rad (the barriers sit at kb = 0.9 rad on every vehicle). Success: no
  early stop (barrier crossing, fly-away, ground) and back within 1 cm of the hover point after
  10 s. Deterministic (ideal sensors): one seed.
scenarios: [../scenarios/roll_0p2.yaml]
set:
  - duration=10
  - "thresholds={position_error_final_m: 0.01}"
axes:
  plant.vehicle: [crazyflie, hummingbird, px4_quadx]
  initial.attitude[0]: {start: 0.0, stop: 0.8, step: 0.1}
  initial.attitude[1]: {start: 0.0, stop: 0.8, step: 0.1}
  form:
    cases:
      paper: [controller.name=hierarchical_blf, "controller.gains={}"]
      bounded: [controller.name=hierarchical_blf, "controller.gains={xy_levels: true}"]
summary: [position_error_max_m, position_error_final_m, barrier_margin_min, rotor_saturation_fraction]
plot: {x: "initial.attitude[0]", y: "initial.attitude[1]", metric: barrier_margin_min}
