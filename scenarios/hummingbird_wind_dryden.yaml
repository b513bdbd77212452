name: hummingbird_wind_dryden
description: >
  AscTec Hummingbird hovering in a 5 m/s wind with Dryden turbulence (MIL-F-8785C, as a velocity:
  sigma 1, 1, 0.5 m/s, scale lengths 50, 50, 20 m), 20 s; the wind acts only through the vehicle's
  air model. Measured: position error 25.4 mm at most, 14.7 mm RMS (tests/test_aero.py checks the
  steady offset of hovering in a constant 3 m/s wind, 10.1 mm, against its closed form), tilt up
  to 0.60 rad in the gusts, rotors at their limit 2.0 % of the time, tilt-estimate error 2.9e-5
  rad at most (with the paper's printed gains: 23.2 mm, 14.0 mm RMS, 2.6 %, 3.4e-5 rad).
  Thresholds: measured x about 1.5.
duration: 20.0
plant:
  vehicle: hummingbird
initial:
  position: [0.0, 0.0, 2.0]
reference:
  type: hover
disturbances:
  wind:
    - {type: turbulence, sigma: [1.0, 1.0, 0.5], length_scale: [50.0, 50.0, 20.0], airspeed: 5.0,
       mean_wind: [5.0, 0.0, 0.0]}
controller:
  name: hierarchical_blf
thresholds:
  position_error_max_m: 0.038
  position_error_rms_m: 0.022
  tilt_estimate_error_max_rad: 4.3e-5
  rotor_saturation_fraction: 0.03
