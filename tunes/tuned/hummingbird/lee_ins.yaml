# Tuned gains of lee_ins: trial 23 of tune 'bench_hummingbird_lee_ins' (mean position_error_rms_m 0.0876 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_hummingbird_lee_ins.yaml --out runs/tune_bench/hummingbird/lee_ins --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_ins --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_ins, gains: <this mapping>}
kx: [61.60699561326976, 61.60699561326976, 34.43200329981584]
kv: [11.9018950293003, 22.39921954579555, 4.371747054056668]
