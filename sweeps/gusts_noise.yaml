name: gusts_noise
description: >
  The gusts scenario (a 2 N lateral 1-cosine gust, a 0.5 Hz gust along x, a yaw-torque gust) is
  deterministic, so 100 seeds of it as written would be one sample 100 times: here it flies under
  the motion-capture position noise of noise_mocap (0.1 mm, 200 Hz, 5 ms latency), drawn from
  the seed, 10 s, 100 seeds per controller (as in robustness.yaml).
scenarios: [../scenarios/gusts.yaml]
set:
  - duration=10
  - "sensors.position={noise_std: 1.0e-4, rate: 200.0, latency: 0.005}"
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
