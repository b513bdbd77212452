name: bench_paper
description: >
  The benchmark's standard training set, paper's controller (hierarchical_blf): Dryden turbulence
  and GNSS-grade position (2 cm at 10 Hz), both at their full 20 s, 2 training seeds per
  scenario; its position gains kp, kd, its filter gains A, B (wide log ranges around the printed 160, 20, 40, 30; the
  noise_gnss scenario's own softened set 4, 4, 4, 3 is inside) and the x/y form. The same budget
  as every bench_* tune: 24 trials in batches of 8 (TPE, seed 0), then 5 test seeds.
controller: hierarchical_blf
scenarios: [../scenarios/turbulence.yaml, ../scenarios/noise_gnss.yaml]
seeds: 2
search:
  kp: {low: 2.0, high: 640.0, log: true}
  kd: {low: 2.0, high: 80.0, log: true}
  A: {low: 2.0, high: 80.0, log: true}
  B: {low: 2.0, high: 60.0, log: true}
  xy_levels: [false, true]
objective: {metric: position_error_rms_m, aggregate: mean}
trials: 24
batch: 8
sampler: tpe
seed: 0
test_seeds: 5
