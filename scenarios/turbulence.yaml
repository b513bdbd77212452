name: turbulence
description: >
  Dryden turbulence (sigma 1 m/s per axis, length scales 50 m horizontal / 20 m vertical, 5 m/s
  mean wind along x, 10 m/s airspeed) through a linear drag of 0.5 N s/m, hovering, 20 s. The
  mean wind alone pushes 2.5 N (a steady offset of about 14 mm); the turbulence adds a random
  force of about 0.5 N RMS. This runs the bounded-level x/y form (CONTROL_SPEC 4.5): expect
  errors of a few centimetres. The paper's form (xy_levels: false) fails here: the tilt guard acts
  most of the time, the filter winds up and the roll error crosses its barrier after about 7 s
  (see the benchmark matrix).
duration: 20.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
disturbances:
  force:
    - type: turbulence
      sigma: [1.0, 1.0, 1.0]
      length_scale: [50.0, 50.0, 20.0]
      airspeed: 10.0
      mean_wind: [5.0, 0.0, 0.0]
      drag_coefficient: 0.5
controller:
  name: hierarchical_blf
  gains: {xy_levels: true}
thresholds:               # measured x about 1.5 (see the benchmark table)
  position_error_max_m: 0.054
  position_error_rms_m: 0.025
