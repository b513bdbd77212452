name: px4_quadx_circle_air
description: >
  PX4 SIH quad-x in real air (assets/px4_quadx.xml: RotorPy's quadratic frame drag and the ground
  effect; neither SIH nor RotorPy gives it rotor drag, docs/vehicles.md), horizontal circle of
  radius 2 m, 4.2 s per revolution (2.99 m/s, 4.5 m/s^2) after a 3 s spin-up, still air, 12 s.
  Measured: tracking 37.8 mm at most, 27.4 mm RMS, against 47.3 mm and 35.9 mm with
  plant.aerodynamics=off (the slow derived gains, a 50 ms motor lag, lag the circle; the frame
  drag, 0.09 N here, trims that lag); tilt up to 0.44 rad, rotors 663 to 784 rad/s (limit 1000),
  no saturation; tilt-estimate error 6.6e-6 rad at most (5.9e-6 without air). Thresholds:
  measured x about 1.5.
duration: 12.0
plant:
  vehicle: px4_quadx
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: circle
  params: {radius: 2.0, period: 4.2, ramp: 3.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.057
  position_error_rms_m: 0.042
  tilt_estimate_error_max_rad: 9.9e-6
  rotor_saturation_fraction: 0.0
