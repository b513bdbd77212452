name: bench_lee_estimated
description: >
  The benchmark's standard training set (see bench_paper), Lee's geometric controller with a
  finite-difference velocity (lee_estimated): its position gain kx, velocity gains kv per axis and
  the velocity filter's cut-off, on wide log ranges around the defaults (16, 5.6/5.6/7.0, 15 Hz);
  the attitude loop keeps its defaults. The same budget as every bench_* tune.
controller: lee_estimated
scenarios: [../scenarios/turbulence.yaml, ../scenarios/noise_gnss.yaml]
seeds: 2
search:
  kx: {low: 0.5, high: 200.0, log: true}
  kv[0]: {low: 0.3, high: 40.0, log: true}
  kv[1]: {low: 0.3, high: 40.0, log: true}
  kv[2]: {low: 0.3, high: 40.0, log: true}
  velocity_cutoff_hz: {low: 0.5, high: 50.0, log: true}
objective: {metric: position_error_rms_m, aggregate: mean}
trials: 24
batch: 8
sampler: tpe
seed: 0
test_seeds: 5
