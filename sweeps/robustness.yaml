name: robustness
description: >
  The noise and turbulence scenarios over 100 seeds per controller (sensor noise and turbulence
  are drawn from the seed), each cut to 10 s (the thresholds are the scenarios' own, set for the
  full-length runs). paper: the printed gains; paper_bounded: with the bounded-level x/y form;
  lee_estimated: Lee et al. SE(3) control with a finite-difference velocity.
scenarios:
  - ../scenarios/noise_mocap.yaml
  - ../scenarios/noise_gnss.yaml
  - ../scenarios/gyro_noise_bias.yaml
  - ../scenarios/turbulence.yaml
set: [duration=10]
axes:
  controller:
    cases:
      paper: [controller.name=hierarchical_blf, "controller.gains={}", "controller.oracle=[]"]
      paper_bounded:
        - controller.name=hierarchical_blf
        - "controller.gains={xy_levels: true}"
        - "controller.oracle=[]"
      lee_estimated: [controller.name=lee_estimated, "controller.gains={}", "controller.oracle=[]"]
seeds: 100
summary: [position_error_rms_m, position_error_max_m, rotor_saturation_fraction]
plot: {x: controller, metric: position_error_rms_m}
