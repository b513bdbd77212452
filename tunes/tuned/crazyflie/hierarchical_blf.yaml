# Tuned gains of hierarchical_blf: trial 22 of tune 'bench_crazyflie_paper' (mean position_error_rms_m 9.936 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_crazyflie_paper.yaml --out runs/tune_bench/crazyflie/paper --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=hierarchical_blf --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: hierarchical_blf, gains: <this mapping>}
A: [8.80487755010463, 8.80487755010463, 29.17902987498035]
B: [0.5610584533110546, 0.5610584533110546, 1.859326410573307]
kp: [0.0734768176959128, 0.0734768176959128, 0.8069477124015837]
kd: [0.4391576756788788, 0.4391576756788788, 1.4553518621401687]
xy_levels: true
