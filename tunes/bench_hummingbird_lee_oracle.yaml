name: bench_hummingbird_lee_oracle
description: >
  bench_lee_oracle on the hummingbird (plant.vehicle=hummingbird, its derived default gains): the benchmark's
  standard training set (turbulence and noise_gnss at their full 20 s, training seeds 0 and 1),
  Lee's geometric controller fed the TRUE velocity (lee_oracle, an oracle channel): its position gain kx and velocity gains kv per axis; the attitude loop keeps its defaults. Every range is bench_lee_oracle's ranges (kx 0.5..200, kv 0.3..40 around the printed 16, 5.6/5.6/7.0) as factors on the default (relative: true), so the
  same factors span the hummingbird's derived defaults (trial 0, factor 1). The same budget as every
  bench_* tune: 24 trials in batches of 8 (TPE, seed 0), then 5 test seeds.
controller: lee_oracle
vehicle: hummingbird
scenarios: [../scenarios/turbulence.yaml, ../scenarios/noise_gnss.yaml]
seeds: 2
search:
  kx: {low: 0.03125, high: 12.5, log: true, relative: true}
  kv[0]: {low: 0.053571428571428575, high: 7.142857142857143, log: true, relative: true}
  kv[1]: {low: 0.053571428571428575, high: 7.142857142857143, log: true, relative: true}
  kv[2]: {low: 0.04285714285714286, high: 5.714285714285714, log: true, relative: true}
objective: {metric: position_error_rms_m, aggregate: mean}
trials: 24
batch: 8
sampler: tpe
seed: 0
test_seeds: 5
