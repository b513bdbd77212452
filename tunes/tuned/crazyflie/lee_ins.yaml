# Tuned gains of lee_ins: trial 21 of tune 'bench_crazyflie_lee_ins' (mean position_error_rms_m 9.936 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_crazyflie_lee_ins.yaml --out runs/tune_bench/crazyflie/lee_ins --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_ins --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_ins, gains: <this mapping>}
kx: [1.7863561799276426, 1.7863561799276426, 0.533833433161012]
kv: [4.676775678974678, 4.106161194510733, 0.20158927275670568]
