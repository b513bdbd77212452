name: smoke
description: >
  A tiny tune for CI and for trying the machinery: the paper's controller's kp and kd on 1 s of
  the motion-capture-noise scenario, two training seeds, 8 trials in batches of 4, then the
  defaults against the best on 4 test seeds (24 runs of 1 s, a few seconds).
controller: hierarchical_blf
scenarios: [../scenarios/noise_mocap.yaml]
set: [duration=1]
seeds: 2
search:
  kp: {low: 40.0, high: 640.0, log: true}
  kd: {low: 5.0, high: 80.0, log: true}
objective: {metric: position_error_rms_m, aggregate: mean}
trials: 8
batch: 4
sampler: tpe
seed: 0
test_seeds: 4
