name: px4_quadx_wind_dryden
description: >
  PX4 SIH quad-x hovering in a 5 m/s wind with Dryden turbulence (MIL-F-8785C, as a velocity: sigma
  1, 1, 0.5 m/s, scale lengths 50, 50, 20 m), 10 s; the wind acts only through the frame drag (the
  mean wind: 0.25 N, 2.5 % of the weight). Over seeds 0..19: position error 38.4 mm at most
  (median; p90 59.7 mm), 31.1 mm RMS (median), no saturation, tilt-estimate error 3.0e-7 rad at
  most; every seed completes. Judged over seeds (the turbulence is seeded), see the thresholds.
duration: 10.0
plant:
  vehicle: px4_quadx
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
#   python -m quadmj.run scenarios/px4_quadx_wind_dryden.yaml --set statistics.seeds=20 --no-record):
# each seed: 1.5 x the 75th percentile of the 20 seeds (all 20 meet it); the tilt-estimate
# limit 1.5 x the largest (seed 0's); statistics: about 1.5 x their median / p90; success_rate:
# the Wilson 95 % lower bound of 20/20 (0.84), rounded down.
thresholds:
  position_error_max_m: 0.071           # p75 47.4 mm
  position_error_rms_m: 0.056           # p75 36.8 mm
  tilt_estimate_error_max_rad: 4.6e-7   # max 3.0e-7
  rotor_saturation_fraction: 0.0
statistics:
  seeds: 10
  success_rate: 0.8
  thresholds:
    position_error_max_m: {median: 0.058, p90: 0.09}      # 38.4, 59.7 mm
    position_error_rms_m: {median: 0.047}                 # 31.1 mm
