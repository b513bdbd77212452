name: hover_yaw
description: >
  The seed paper's own simulation (paper section 6, CONTROL_SPEC section 8), 40 s, with the
  paper's printed gains: x_d = y_d = 0, z_d = -(1 - exp(-t/10)) (a 1 m descent in this z-up world,
  from a start 3 m above the floor so that ground contact never decides the run), psi_d = pi/4 for
  20 <= t < 30 s. It excites neither x nor y: roll and pitch stay exactly zero. Expect (CONTROL_SPEC
  11) max |e_z| about 4.7 mm at the start (the reference starts with -0.1 m/s against a vehicle at
  rest), RMS e_z about 0.24 mm, yaw error against the prefiltered yaw below 1 mrad, rotors within
  about 385-509 rad/s and no saturation.
duration: 40.0
timestep: 0.001
seed: 0
initial:
  position: [0.0, 0.0, 3.0]
reference:
  type: paper
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.0055
  position_error_rms_m: 0.0003
  position_error_max_m_xyz: [1.0e-9, 1.0e-9, 0.0055]
  attitude_error_max_rad_rpy: [1.0e-9, 1.0e-9, 0.001]
  yaw_settling_time_s: 1.8
  rotor_saturation_fraction: 0.0
  rotor_speed_max_rad_s: 520.0
  barrier_margin_min: 0.99
