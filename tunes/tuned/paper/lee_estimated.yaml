# Tuned gains of lee_estimated: trial 9 of tune 'bench_lee_estimated' (mean position_error_rms_m 0.567 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_lee_estimated.yaml --out runs/tune_bench/lee_estimated --jobs 2 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_estimated --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_estimated, gains: <this mapping>}
kx: 4.309542112759558
kv: [2.5455837062524838, 9.110554423712147, 0.40280670614762165]
velocity_cutoff_hz: 10.777137782723747
