name: noise_mocap
description: >
  Motion-capture-grade position measurement: 0.1 mm white noise sampled at 200 Hz with 5 ms
  latency, on the paper scenario (40 s). The filter's high-frequency gain kp + kd B = 760 s^-2
  amplifies position noise into U, the command filter differentiates it and K_e multiplies it
  (CONTROL_SPEC 10). Expect sub-millimetre tracking with rotor-speed chatter, little or no
  saturation.
duration: 40.0
initial:
  position: [0.0, 0.0, 3.0]
reference:
  type: paper
sensors:
  position: {noise_std: 1.0e-4, rate: 200.0, latency: 0.005}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.006
  position_error_rms_m: 0.002
