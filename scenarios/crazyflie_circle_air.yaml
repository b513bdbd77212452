name: crazyflie_circle_air
description: >
  Crazyflie 2.x in real air (assets/crazyflie.xml: RotorPy's rotor drag and induced inflow, ground
  effect; it has no frame drag or translational lift), horizontal circle of radius 1 m, 3.2 s per
  revolution (1.96 m/s, 3.85 m/s^2, a lean of 0.37 rad) after a 3 s spin-up, still air, 12 s: the
  top of the 30 g airframe's envelope. Measured: tracking 71.7 mm at most, 25.9 mm RMS, against
  148 mm and 119 mm with plant.aerodynamics=off: its derived gains are slow (a 72 ms motor lag,
  docs/vehicles.md), the vacuum run lags the circle, and the rotor drag, which leans the vehicle
  as the reference's own acceleration does, halves that lag. Rotors 1696 to 1792 rad/s (limit
  2500), no saturation; tilt-estimate error 1.2e-5 rad at most (7.2e-6 without air). Thresholds:
  measured x about 1.5.
duration: 12.0
plant:
  vehicle: crazyflie
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: circle
  params: {radius: 1.0, period: 3.2, ramp: 3.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.11
  position_error_rms_m: 0.039
  tilt_estimate_error_max_rad: 1.9e-5
  rotor_saturation_fraction: 0.0
