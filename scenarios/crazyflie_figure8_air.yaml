name: crazyflie_figure8_air
description: >
  Crazyflie 2.x in real air (assets/crazyflie.xml), horizontal figure-8 of size 1 m, 4.4 s per
  period after a 3 s spin-up (2.02 m/s through the crossing, up to 4.1 m/s^2), constant yaw, still
  air, 12 s. Measured: tracking 120.5 mm at most, 75.1 mm RMS, against 223 mm and 140 mm with
  plant.aerodynamics=off (the slow derived gains lag the figure; the rotor drag halves the lag,
  as on crazyflie_circle_air); tilt up to 0.51 rad, rotors 1671 to 1839 rad/s, no saturation;
  tilt-estimate error 3.1e-5 rad at most (3.7e-5 without air). Thresholds: measured x about 1.5.
duration: 12.0
plant:
  vehicle: crazyflie
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: figure8
  params: {size: 1.0, period: 4.4, ramp: 3.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.18
  position_error_rms_m: 0.113
  tilt_estimate_error_max_rad: 4.7e-5
  rotor_saturation_fraction: 0.0
