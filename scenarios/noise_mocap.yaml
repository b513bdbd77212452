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
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.0065
  position_error_rms_m: 0.00055
  rotor_saturation_fraction: 0.6
