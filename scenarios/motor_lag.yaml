name: motor_lag
description: >
  First-order motor lag of 20 ms (MuJoCo actuator dynamics) that the controller does not model,
  on the 1 m x step (8 s). The rate loop's crossover (K_e/I = 290 rad/s) is far above the motor
  bandwidth of 50 rad/s, so the lag eats phase margin. Measured: it survives with about 0.64 mm
  at most (against 0.51 mm with ideal motors) and the rotors at a limit 1.4 % of the time.
duration: 8.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: min_jerk_step
  params: {end: [1.0, 0.0, 0.0], t0: 1.0, duration: 2.0}
plant:
  motor_time_constant: 0.02
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.001
  rotor_saturation_fraction: 0.03
  barrier_margin_min: 0.95
