name: heavy_hover
description: >
  Hover on a plant 20 % heavier than the controller's model, 20 s. The paper's controller
  settles 12.3 mm low (scenarios/mass_plus20.yaml of quadmj); the integrator removes the offset
  (measured: 3e-11 m at the end, 12 mm at most while it winds up).
duration: 20.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
plant:
  mass_scale: 1.2
controller:
  name: blf_integral
  gains: {ki_z: 1.0}
thresholds:
  position_error_final_m: 1.0e-4
  position_error_max_m: 0.02
