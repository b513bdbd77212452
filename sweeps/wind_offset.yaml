name: wind_offset
description: >
  Steady position offset under a constant wind force along +x (from t = 1 s, hovering, 10 s),
  against its magnitude, for the paper form and the bounded-level form. Without integral action
  the position loop settles where its level balances the force: e = atanh(F / (m kp)) (paper
  form), e = (Lp / kp) atanh(F / (m Lp)) (bounded-level form, which cannot hold F >= m Lp).
  Deterministic (ideal sensors): one seed. Success: the run completed (no thresholds).
scenarios: [../scenarios/wind_1n.yaml]
set: [duration=10, "thresholds={}"]
axes:
  disturbances.force[0].value[0]: {start: 0.0, stop: 4.0, step: 0.25}
  form:
    cases:
      paper: ["controller.gains={}"]
      bounded: ["controller.gains={xy_levels: true}"]
summary: [position_error_final_m, position_error_max_m, rotor_saturation_fraction]
plot: {x: "disturbances.force[0].value[0]", metric: position_error_final_m}
