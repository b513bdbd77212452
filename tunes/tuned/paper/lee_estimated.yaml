# Tuned gains of lee_estimated: trial 19 of tune 'bench_lee_estimated' (mean position_error_rms_m 0.4255 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_lee_estimated.yaml --out runs/tune_bench/lee_estimated --jobs 2 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_estimated --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_estimated, gains: <this mapping>}
kx: 3.1185300638723623
kv: [0.7887195502768246, 0.9671059343239503, 0.5993037740071822]
velocity_cutoff_hz: 0.9079361540259596
