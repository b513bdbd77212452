name: px4_quadx_figure8_air
description: >
  PX4 SIH quad-x in real air (assets/px4_quadx.xml), horizontal figure-8 of size 2 m, 5.6 s per
  period after a 3 s spin-up (3.17 m/s through the crossing, up to 5.0 m/s^2), constant yaw (the
  airframe's yaw authority is too small to follow the heading: docs/vehicles.md), still air, 12 s.
  Measured: tracking 65.3 mm at most, 39.2 mm RMS, against 71.2 mm and 43.7 mm with
  plant.aerodynamics=off; tilt up to 0.51 rad, rotors 628 to 826 rad/s, no saturation;
  tilt-estimate error 2.3e-5 rad at most (the same without air). Thresholds: measured x about
  1.5.
duration: 12.0
plant:
  vehicle: px4_quadx
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: figure8
  params: {size: 2.0, period: 5.6, ramp: 3.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.098
  position_error_rms_m: 0.059
  tilt_estimate_error_max_rad: 3.5e-5
  rotor_saturation_fraction: 0.0
