# Tuned gains of lee_estimated: trial 9 of tune 'bench_hummingbird_lee_estimated' (mean position_error_rms_m 0.8545 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_hummingbird_lee_estimated.yaml --out runs/tune_bench/hummingbird/lee_estimated --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_estimated --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_estimated, gains: <this mapping>}
kx: [4.3095421127595595, 4.3095421127595595, 2.4085928354420685]
kv: [2.5455837062524833, 9.110554423712147, 0.30113610092617865]
velocity_cutoff_hz: 8.056929543383168
