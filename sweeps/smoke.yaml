name: smoke
description: >
  A tiny sweep for CI and for trying the machinery: mass error x initial pitch under
  motion-capture noise, two seeds per cell, 1 s runs (8 runs, a few seconds).
scenarios: [../scenarios/noise_mocap.yaml]
set: [duration=1]
axes:
  plant.mass_scale: [0.9, 1.1]
  initial.attitude[1]: [0.0, 0.1]
seeds: 2
