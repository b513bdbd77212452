# Tuned gains of lee_estimated: trial 23 of tune 'bench_px4_quadx_lee_estimated' (mean position_error_rms_m 0.6399 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_px4_quadx_lee_estimated.yaml --out runs/tune_bench/px4_quadx/lee_estimated --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_estimated --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_estimated, gains: <this mapping>}
kx: [2.083547734235439, 2.083547734235439, 0.5523766811855334]
kv: [3.0042894361362236, 0.7138679207853004, 3.458270283222893]
velocity_cutoff_hz: 9.140083107294865
