name: roll_0p3
description: >
  Hover from an initial roll of 0.3 rad, 10 s, with the bounded-level x/y form (CONTROL_SPEC 4.5,
  Lp = Ld = 2.5 m/s^2), which recovers. The paper's form (xy_levels: false) does not: the
  saturated roll recovery lets y drift, kp = 160 then saturates the tilt guard, the velocity-free
  filter winds up and the roll error crosses the barrier (metre-scale y errors). The benchmark
  matrix (python -m quadmj.bench) runs both; expect the bounded form to peak at about 3 cm in y.
duration: 10.0
initial:
  position: [0.0, 0.0, 2.0]
  attitude: [0.3, 0.0, 0.0]
reference:
  type: hover
controller:
  name: hierarchical_blf
  gains: {xy_levels: true}
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m_xyz: [0.0005, 0.045, 0.0065]
  position_error_final_m: 1.0e-3
  barrier_margin_min: 0.48
