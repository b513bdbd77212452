name: bench_px4_quadx_paper
description: >
  bench_paper on the px4_quadx (plant.vehicle=px4_quadx, its derived default gains): the benchmark's
  standard training set (turbulence and noise_gnss at their full 20 s, training seeds 0 and 1),
  the paper's controller (hierarchical_blf): its position gains kp, kd, its filter gains A, B and the x/y form (the bench_paper search). Every range is bench_paper's ranges (kp 2..640, kd 2..80, A 2..80, B 2..60 around the printed 160, 20, 40, 30) as factors on the default (relative: true), so the
  same factors span the px4_quadx's derived defaults (trial 0, factor 1). The same budget as every
  bench_* tune: 24 trials in batches of 8 (TPE, seed 0), then 5 test seeds.
controller: hierarchical_blf
vehicle: px4_quadx
scenarios: [../scenarios/turbulence.yaml, ../scenarios/noise_gnss.yaml]
seeds: 2
search:
  kp: {low: 0.0125, high: 4.0, log: true, relative: true}
  kd: {low: 0.1, high: 4.0, log: true, relative: true}
  A: {low: 0.05, high: 2.0, log: true, relative: true}
  B: {low: 0.06666666666666667, high: 2.0, log: true, relative: true}
  xy_levels: [false, true]
objective: {metric: position_error_rms_m, aggregate: mean}
trials: 24
batch: 8
sampler: tpe
seed: 0
test_seeds: 5
