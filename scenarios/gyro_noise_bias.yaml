name: gyro_noise_bias
description: >
  Gyro with 0.01 rad/s white noise, a 0.005 rad/s initial bias per axis and a 1e-4 rad/s/sqrt(s)
  bias walk, plus 1 mrad attitude noise, on a hover with a 1 m x step (10 s). The rate loop
  feeds the gyro through K_e = 7 N m s, so noise shows in the rotor speeds; an uncompensated
  bias is a constant torque the attitude loop's proportional action must hold. Expect about
  0.5 mm at most and attitude errors of 1-2 mrad.
duration: 10.0
seed: 3
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: min_jerk_step
  params: {end: [1.0, 0.0, 0.0], t0: 1.0, duration: 2.0}
sensors:
  gyro: {noise_std: 0.01, bias_initial_std: 0.005, bias_walk_std: 1.0e-4}
  attitude: {noise_std: 1.0e-3}
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.00075
  attitude_error_max_rad_rpy: [0.0014, 0.0021, 0.0026]
