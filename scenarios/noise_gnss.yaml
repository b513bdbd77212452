name: noise_gnss
description: >
  GNSS-grade position measurement: 2 cm white noise (horizontal and vertical) at 10 Hz with 50 ms
  latency, hovering, 20 s. Far outside the paper's design point: its filter is a 40 rad/s
  dirty derivative of a signal that jumps every 100 ms. This scenario runs the paper's gains
  softened for the sensor (kp 4, kd 4, A 4, B 3: the same structure, bandwidth matched to the
  10 Hz sensor) and the benchmark shows the printed gains against it. The onboard estimator is
  softened the same way (TMO bandwidth 1 rad/s, k_attitude 0.3, k_bias 0.1): with its default
  10 rad/s it turns the 2 cm noise and the 100 ms-old samples into 0.1 rad of tilt-estimate error
  and the vehicle flies metres off (measured 2.95 m). Measured with these settings: 90 mm at
  most, 38 mm RMS (91 / 39 mm on the true attitude), tilt-estimate error 0.3 mrad at most. Expect
  errors of a few centimetres, dominated by the noise itself (over seeds 0..19: 47-133 mm at most,
  27-53 mm RMS), so the verdict is over seeds (see the thresholds).
duration: 20.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
sensors:
  position: {noise_std: 0.02, rate: 10.0, latency: 0.05}
estimator: {position_bandwidth: 1.0, k_attitude: 0.3, k_bias: 0.1}
controller:
  name: hierarchical_blf
  gains: {kp: 4.0, kd: 4.0, A: 4.0, B: 3.0}
# Judged over seeds 0..9 (the recording and the top-level metrics are seed 0's). Numbers from seeds
# 0..19 of this file (2026-12-20, the per-seed values are in the table of
#   python -m quadmj.run scenarios/noise_gnss.yaml --set statistics.seeds=20 --no-record):
# each seed: 1.5 x the worst of the 20 seeds; statistics: 1.5 x their median / p95 over the 20;
# success_rate: the Wilson 95 % lower bound of 20/20, rounded down.
thresholds:
  position_error_max_m: 0.2             # worst seed 133 mm
  position_error_rms_m: 0.08            # worst 53 mm
statistics:
  seeds: 10
  success_rate: 0.8
  thresholds:
    position_error_max_m: {median: 0.11, p95: 0.16}        # 75, 105 mm
    position_error_rms_m: {median: 0.06}                   # 39 mm
