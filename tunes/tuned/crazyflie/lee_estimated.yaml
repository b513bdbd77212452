# Tuned gains of lee_estimated: trial 16 of tune 'bench_crazyflie_lee_estimated' (mean position_error_rms_m 9.94 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_crazyflie_lee_estimated.yaml --out runs/tune_bench/crazyflie/lee_estimated --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_estimated --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_estimated, gains: <this mapping>}
kx: [0.983365882765379, 0.983365882765379, 0.29386837359127055]
kv: [2.932716757339257, 1.1442491546854299, 0.7845185615166423]
velocity_cutoff_hz: 0.39698313483253356
