name: hummingbird_circle_air
description: >
  AscTec Hummingbird in real air (every aerodynamic term of assets/hummingbird.xml: rotor drag,
  induced inflow, translational lift, frame drag, ground effect), horizontal circle of radius 1.5
  m, 4.0 s per revolution (2.36 m/s, 3.7 m/s^2) after a 3 s spin-up, still air, 15 s. Measured
  (still air, RotorPy's coefficients): tracking 6.65 mm at most, 6.2 mm RMS, against 0.57 mm with
  plant.aerodynamics=off: the paper's controller models no drag, and the H force (about 0.5 N
  here) is a disturbance its position loop holds off without integral action; no rotor at its 838
  rad/s limit (468 to 498 rad/s; with the paper's printed gains, whose yaw and vertical loops are
  1/0.60 and 1/0.75 times the Hummingbird's derived ones, docs/vehicles.md, the rotors swing from
  347 to 595 rad/s and sit at a limit 3.2 % of the time); tilt-estimate error 1.1e-5 rad at most
  (3.0e-6 without air): the estimator does not take the drag for a tilt (docs/estimation.md).
  Thresholds: measured x about 1.5.
duration: 15.0
plant:
  vehicle: hummingbird
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: circle
  params: {radius: 1.5, period: 4.0, ramp: 3.0}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.010
  position_error_rms_m: 0.0093
  tilt_estimate_error_max_rad: 1.6e-5
  rotor_saturation_fraction: 0.0
