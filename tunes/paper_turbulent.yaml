name: paper_turbulent
description: >
  The paper's controller on the brisk circle and in Dryden turbulence (8 s each, 4 training seeds
  per scenario): its position gains kp and kd on log ranges around the printed 160 and 20, and
  the x/y form (the paper's, or the bounded-level form of CONTROL_SPEC 4.5). 64 trials in batches
  of 8 (512 runs), then the printed gains against the best on 20 test seeds per scenario.
controller: hierarchical_blf
scenarios: [../scenarios/circle_brisk.yaml, ../scenarios/turbulence.yaml]
set: [duration=8]
seeds: 4
search:
  kp: {low: 40.0, high: 640.0, log: true}
  kd: {low: 5.0, high: 80.0, log: true}
  xy_levels: [false, true]
objective: {metric: position_error_rms_m, aggregate: mean}
trials: 64
batch: 8
sampler: tpe
seed: 0
test_seeds: 20
