name: wind_1n
description: >
  Constant 1 N wind along +x from t = 1 s, hovering, 10 s. Without integral action the position
  loop settles with a steady offset where kp tanh(e_x) balances the force: e_x = atanh(1 N /
  (m kp)) = 5.35 mm (CONTROL_SPEC 10). Expect that offset (downwind, +x) and nothing else.
duration: 10.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
disturbances:
  force:
    - {type: step, value: [1.0, 0.0, 0.0], time: 1.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m_xyz: [0.0065, 1.0e-6, 1.0e-4]
  position_error_final_m: 0.0056
