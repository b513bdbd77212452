name: hummingbird_wind_dryden
description: >
  AscTec Hummingbird hovering in a 5 m/s wind with Dryden turbulence (MIL-F-8785C, as a
  velocity: sigma 1, 1, 0.5 m/s, scale lengths 50, 50, 20 m), 20 s; the wind acts only through
  the vehicle's air model.
  Measured: position error 23.2 mm at most, 14.0 mm RMS (tests/test_aero.py checks the steady
  offset of hovering in a constant 3 m/s wind, 10.1 mm, against its closed form), tilt up to
  0.61 rad in the gusts, rotors at their limit 2.6 % of the time, tilt-estimate error 3.4e-5 rad at most.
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
  position_error_max_m: 0.035
  position_error_rms_m: 0.021
  tilt_estimate_error_max_rad: 5.2e-5
  rotor_saturation_fraction: 0.04
