name: turbulence
description: >
  Dryden turbulence (sigma 1 m/s per axis, length scales 50 m horizontal / 20 m vertical, 5 m/s
  mean wind along x, 10 m/s airspeed) through a linear drag of 0.5 N s/m, hovering, 20 s. The
  mean wind alone pushes 2.5 N (a steady offset of about 14 mm); the turbulence adds a random
  force of about 0.5 N RMS. This runs the bounded-level x/y form (CONTROL_SPEC 4.5): expect
  errors of a few centimetres. The paper's form (xy_levels: false) fails here: the tilt guard acts
  most of the time, the filter winds up and the roll error crosses its barrier after about 7 s
  (see the benchmark matrix). Over seeds 0..19 the median run stays within 47 mm (23 mm RMS), but 3
  of the 20 (seeds 1, 2, 11) wander 0.23-0.42 m: a verdict on one seed would be a coin toss, so it
  is over seeds (see the thresholds).
duration: 20.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
disturbances:
  force:
    - type: turbulence
      sigma: [1.0, 1.0, 1.0]
      length_scale: [50.0, 50.0, 20.0]
      airspeed: 10.0
      mean_wind: [5.0, 0.0, 0.0]
      drag_coefficient: 0.5
controller:
  name: hierarchical_blf
  gains: {xy_levels: true}
# Judged over seeds 0..9 (the recording and the top-level metrics are seed 0's). Numbers from seeds
# 0..19 of this file (2026-12-20, the per-seed values are in the table of
#   python -m quadmj.run scenarios/turbulence.yaml --set statistics.seeds=20 --no-record):
# each seed: 1.5 x the 75th percentile of the 20 seeds (17 of 20 meet it); statistics: about 1.5 x
# their median / p90 over the 20; success_rate: the Wilson 95 % lower bound of 17/20, rounded down.
thresholds:
  position_error_max_m: 0.11            # p75 76 mm
  position_error_rms_m: 0.055           # p75 37 mm
statistics:
  seeds: 10
  success_rate: 0.6
  thresholds:
    position_error_max_m: {median: 0.075, p90: 0.37}       # 47, 236 mm
    position_error_rms_m: {median: 0.04}                   # 23 mm
