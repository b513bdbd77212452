name: hummingbird_vibration
description: >
  Rotor vibration on the IMU (issue 21 point 6): hummingbird_circle_air (the Hummingbird in real
  air on a 1.5 m circle at 2.36 m/s, 15 s) with imu_mems's MEMS noise and biases, and each rotor
  shaking the accelerometer by 3.0 m/s^2 at its speed (1P, about 75 Hz here) and 1.5 m/s^2 at
  twice it (2P), and the gyro by 0.02 and 0.01 rad/s, on every axis, random phases per rotor and
  axis: about 4.7 m/s^2 RMS per accelerometer axis, a well-balanced build (ArduPilot calls under 15
  m/s^2 normal, over 30 a problem; docs/estimation.md, "Rotor vibration"). Measured (seed 0):
  tracking 7.7 mm at most (6.65 mm without vibration or IMU errors), tilt-estimate error 26 mrad
  at most; over seeds 0..19 the tilt-estimate error spans 26-57 mrad and the tracking 6.6-10.7
  mm, so the verdict is over seeds. docs/estimation.md has the table against the amplitude.
duration: 15.0
seed: 0
plant:
  vehicle: hummingbird
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: circle
  params: {radius: 1.5, period: 4.0, ramp: 3.0}
sensors:
  gyro:
    noise_std: 0.005
    bias_initial_std: 0.01
    bias_walk_std: 1.0e-4
    vibration: {amplitude: 0.02, harmonic2: 0.01}
  accelerometer:
    noise_std: 0.03
    bias_initial_std: 0.02
    bias_walk_std: 1.0e-3
    vibration: {amplitude: 3.0, harmonic2: 1.5}
controller:
  name: hierarchical_blf
# Judged over seeds 0..9 (the recording and the top-level metrics are seed 0's). Numbers from seeds
# 0..19 of this file (2026-12-20, the per-seed values are in the JSON of
#   python -m quadmj.run scenarios/hummingbird_vibration.yaml --set statistics.seeds=20 --no-record --json):
# each seed: 1.5 x the worst of the 20 seeds; statistics: 1.5 x their median / p95 over the 20;
# success_rate: the Wilson 95 % lower bound of 20/20, rounded down.
thresholds:
  position_error_max_m: 0.016           # worst seed 10.7 mm
  position_error_rms_m: 0.013           # worst 8.5 mm
  tilt_estimate_error_max_rad: 0.085    # worst 57 mrad
  yaw_drift_rate_rad_s: 0.007           # worst 4.6e-3 rad/s
  rotor_saturation_fraction: 0.0095     # worst 0.63 %
statistics:
  seeds: 10
  success_rate: 0.8
  thresholds:
    position_error_max_m: {median: 0.012, p95: 0.015}     # 8.1, 9.9 mm
    position_error_rms_m: {median: 0.0095}                # 6.3 mm
    tilt_estimate_error_max_rad: {median: 0.057, p95: 0.081}  # 38, 54 mrad
