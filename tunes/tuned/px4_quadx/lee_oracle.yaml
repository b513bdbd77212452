# Tuned gains of lee_oracle: trial 19 of tune 'bench_px4_quadx_lee_oracle' (mean position_error_rms_m 0.07751 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_px4_quadx_lee_oracle.yaml --out runs/tune_bench/px4_quadx/lee_oracle --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_oracle --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_oracle, gains: <this mapping>}
kx: [29.840028930332572, 29.840028930332572, 7.9109952108036765]
kv: [14.280389157128122, 7.2708050149730585, 1.4649948405907514]
