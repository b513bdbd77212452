name: heavy_step_noisy
description: >
  A 1 m x step on the 20 % heavier plant with motion-capture noise (0.1 mm at 200 Hz), 10 s,
  judged over seeds 0..3: every seed must end within 1 mm of the reference (measured 0.04-0.18
  mm; the paper's controller, --set controller.name=hierarchical_blf, ends 12.3 mm off and fails).
duration: 10.0
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: min_jerk_step
  params: {end: [1.0, 0.0, 0.0], t0: 1.0, duration: 2.0}
plant:
  mass_scale: 1.2
sensors:
  position: {noise_std: 1.0e-4, rate: 200.0}
controller:
  name: blf_integral
thresholds:
  position_error_final_m: 0.001
statistics:
  seeds: 4
  success_rate: 1.0
  thresholds:
    position_error_max_m: {max: 0.018}   # measured 12.1 mm (the transient before the integrator)
