name: mass_plus20
description: >
  The plant is 20 % heavier than the controller believes (mass x 1.2; the controller keeps the
  nominal 1.169 kg), paper scenario, 40 s. Without integral action z settles below the
  reference by e_z = -atanh(0.2 g / kp) = -12.3 mm (CONTROL_SPEC 10). Expect that offset.
duration: 40.0
initial:
  position: [0.0, 0.0, 3.0]
reference:
  type: paper
plant:
  mass_scale: 1.2
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.016
  position_error_final_m: 0.0125
