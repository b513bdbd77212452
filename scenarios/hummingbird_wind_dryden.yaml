name: hummingbird_wind_dryden
description: >
  AscTec Hummingbird hovering in a 5 m/s wind with Dryden turbulence (MIL-F-8785C, as a velocity:
  sigma 1, 1, 0.5 m/s, scale lengths 50, 50, 20 m), 20 s; the wind acts only through the vehicle's
  air model (tests/test_aero.py checks the steady offset of hovering in a constant 3 m/s wind,
  10.1 mm, against its closed form). Over seeds 0..19: position error 23.1 mm at most (median;
  p90 28.4 mm), 16.4 mm RMS (median), rotors at their limit 0.28 % of the time (median; at
  most 2.0 %, seed 0, whose tilt reaches 0.60 rad in the gusts), tilt-estimate error 1.9e-5 rad
  at most (median; seeds 1 and 7 reach 9.6e-5 and 7.8e-5); every seed completes. Seed 0 with
  the paper's printed gains: 23.2 mm, 14.0 mm RMS, 2.6 %, 3.4e-5 rad. Judged over seeds (the
  turbulence is seeded), see the thresholds.
duration: 20.0
plant:
  vehicle: hummingbird
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
disturbances:
  wind:
    - {type: turbulence, sigma: [1.0, 1.0, 0.5], length_scale: [50.0, 50.0, 20.0], airspeed: 5.0,
       mean_wind: [5.0, 0.0, 0.0]}
controller:
  name: hierarchical_blf
# Judged over seeds 0..9 (the recording and the top-level metrics are seed 0's). Numbers from seeds
# 0..19 of this file (2026-12-20, per seed in the table of
#   python -m quadmj.run scenarios/hummingbird_wind_dryden.yaml --set statistics.seeds=20 --no-record):
# each seed: 1.5 x the 75th percentile of the 20 seeds (18 of 20 meet it: seeds 1 and 7 exceed the
# tilt-estimate limit); the saturation limit 1.5 x the largest (seed 0's); statistics: about 1.5 x
# their median / p90; success_rate: the Wilson 95 % lower bound of 18/20 (0.70), rounded down.
thresholds:
  position_error_max_m: 0.040           # p75 26.4 mm, max 31.4 mm
  position_error_rms_m: 0.027           # p75 17.8 mm, max 24.0 mm
  tilt_estimate_error_max_rad: 3.7e-5   # p75 2.5e-5, max 9.6e-5 (seed 1)
  rotor_saturation_fraction: 0.03       # p75 0.0080, max 0.0199 (seed 0)
statistics:
  seeds: 10
  success_rate: 0.6
  thresholds:
    position_error_max_m: {median: 0.035, p90: 0.043}     # 23.1, 28.4 mm
    position_error_rms_m: {median: 0.025}                 # 16.4 mm
