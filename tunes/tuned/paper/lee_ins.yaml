# Tuned gains of lee_ins: trial 0 of tune 'bench_lee_ins' (mean position_error_rms_m 0.07858 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_lee_ins.yaml --out runs/tune_bench/lee_ins --jobs 2 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=lee_ins --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: lee_ins, gains: <this mapping>}
{}
