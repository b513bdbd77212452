name: mass_minus20
description: >
  The plant is 20 % lighter than the controller believes (mass x 0.8), paper scenario, 40 s.
  z settles above the reference by atanh(0.2 g / kp) = 12.3 mm (CONTROL_SPEC 10).
duration: 40.0
initial:
  position: [0.0, 0.0, 3.0]
reference:
  type: paper
plant:
  mass_scale: 0.8
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.016
  position_error_final_m: 0.0125
