name: noise_mocap
description: >
  Motion-capture-grade position measurement: 0.1 mm white noise sampled at 200 Hz with 5 ms
  latency, on the paper scenario (40 s). The filter's high-frequency gain kp + kd B = 760 s^-2
  amplifies position noise into U, the command filter differentiates it and K_e multiplies it
  (CONTROL_SPEC 10). Every 5 ms the held sample steps, and the step becomes a spike of U that the
  command filter differentiates. Expect sub-millimetre tracking after the initial transient, but
  the rotors at a limit about 44 % of the time: the barrier guarantee formally no longer holds.
duration: 40.0
initial:
  position: [0.0, 0.0, 3.0]
reference:
  type: paper
sensors:
  position: {noise_std: 1.0e-4, rate: 200.0, latency: 0.005}
controller:
  name: hierarchical_blf
# Judged over seeds 0..4 (the recording and the top-level metrics are seed 0's). The thresholds
# (seed 0 x about 1.5) hold on every one of seeds 0..19 of this file (2026-12-20, the worst seed
# at 0.70, 0.68 and 0.76 of them;
#   python -m quadmj.run scenarios/noise_mocap.yaml --set statistics.seeds=20 --no-record):
# the noise barely moves these metrics from seed to seed, so five seeds that must all pass suffice.
thresholds:
  position_error_max_m: 0.0065          # seeds 0..19: 4.41-4.57 mm
  position_error_rms_m: 0.00055         # 0.360-0.373 mm
  rotor_saturation_fraction: 0.6        # 0.438-0.455
statistics:
  seeds: 5
  success_rate: 1.0
