name: hummingbird_figure8_air
description: >
  AscTec Hummingbird in real air (every aerodynamic term of assets/hummingbird.xml), horizontal
  figure-8 of size 1.5 m, 5.0 s per period after a 3 s spin-up (2.67 m/s through the crossing,
  up to 4.7 m/s^2), constant yaw, still air, 12 s. Measured: tracking 7.65 mm at most, 5.03 mm
  RMS, against 1.01 mm with plant.aerodynamics=off (the rotor drag is a disturbance the paper's
  controller does not model); tilt up to 0.50 rad, rotors 458 to 512 rad/s (limit 838), no
  saturation; tilt-estimate error 3.2e-5 rad at most (1.9e-5 without air). At 4.5 s per period
  (3.0 m/s, 5.8 m/s^2) the paper's controller saturates its rotors and loses the figure, in air
  and in a vacuum alike (the Lee baselines complete it): 5 s is the brisk end of its envelope.
  Thresholds: measured x about 1.5.
duration: 12.0
plant:
  vehicle: hummingbird
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: figure8
  params: {size: 1.5, period: 5.0, ramp: 3.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.0115
  position_error_rms_m: 0.0076
  tilt_estimate_error_max_rad: 4.9e-5
  rotor_saturation_fraction: 0.0
