name: step_x
description: >
  A 1 m minimum-jerk step in x over 2 s starting at t = 1 s (peak speed 0.94 m/s, peak
  acceleration 1.44 m/s^2), 8 s. The paper's scenario never moves sideways; this one makes the
  attitude loop track a commanded tilt of about 0.15 rad and its command-filtered derivatives.
  Expect about 0.5 mm at most during the move, inside 2 cm (2 % of the step) throughout.
duration: 8.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: min_jerk_step
  params: {end: [1.0, 0.0, 0.0], t0: 1.0, duration: 2.0}
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.00075
  settling_time_s: 0.5
  rotor_saturation_fraction: 0.0
