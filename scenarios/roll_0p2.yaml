name: roll_0p2
description: >
  Hover from an initial roll of 0.2 rad with the paper's gains (CONTROL_SPEC 10-11), 10 s. The
  roll torque demand K_e k_phi e_phi far exceeds the 1.2 N m the rotors can give, so the first
  tenth of a second is saturated (rotors briefly at 0 rad/s) and y drifts. Expect recovery with a
  peak |e_y| of about 13 mm, the barrier never crossed (margin about 0.7).
duration: 10.0
initial:
  position: [0.0, 0.0, 2.0]
  attitude: [0.2, 0.0, 0.0]
reference:
  type: hover
controller:
  name: hierarchical_blf
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m_xyz: [0.0003, 0.015, 0.0025]
  position_error_final_m: 1.0e-4
  barrier_margin_min: 0.65
