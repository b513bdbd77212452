# Tuned gains of lee_oracle: trial 19 of tune 'bench_lee_oracle' (mean position_error_rms_m 0.07397 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_lee_oracle.yaml --out runs/tune_bench/lee_oracle --jobs 2 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_oracle --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_oracle, gains: <this mapping>}
kx: 29.84002893033256
kv: [14.280389157128122, 7.2708050149730585, 2.8452481807469385]
