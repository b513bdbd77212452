name: roa
description: >
  Region of attraction of the paper's controller (hierarchical_blf, printed gains) over the
  initial roll x pitch, in the paper form and in the bounded-level x/y form (CONTROL_SPEC 4.5),
  hovering with real rotor limits. Success: no early stop (barrier crossing, fly-away, ground)
  and back within 1 cm of the hover point after 10 s. Deterministic (ideal sensors): one seed.
scenarios: [../scenarios/roll_0p2.yaml]
set:
  - duration=10
  - "thresholds={position_error_final_m: 0.01}"
axes:
  initial.attitude[0]: {start: 0.0, stop: 0.6, step: 0.05}
  initial.attitude[1]: {start: 0.0, stop: 0.6, step: 0.05}
  form:
    cases:
      paper: [controller.name=hierarchical_blf, "controller.gains={}"]
      bounded: [controller.name=hierarchical_blf, "controller.gains={xy_levels: true}"]
summary: [position_error_max_m, position_error_final_m, barrier_margin_min, rotor_saturation_fraction]
plot: {x: "initial.attitude[0]", y: "initial.attitude[1]", metric: barrier_margin_min}
