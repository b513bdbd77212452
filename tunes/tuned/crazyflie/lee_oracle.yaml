# Tuned gains of lee_oracle: trial 21 of tune 'bench_crazyflie_lee_oracle' (mean position_error_rms_m 9.933 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_crazyflie_lee_oracle.yaml --out runs/tune_bench/crazyflie/lee_oracle --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_oracle --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_oracle, gains: <this mapping>}
kx: [0.6332220208706423, 0.6332220208706423, 0.18923162645437328]
kv: [2.4905637022332368, 0.36448197100560775, 2.869085975082034]
