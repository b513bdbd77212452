# Tuned gains of hierarchical_blf: trial 20 of tune 'bench_paper' (mean position_error_rms_m 0.4611 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_paper.yaml --out runs/tune_bench/paper --jobs 2 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=hierarchical_blf --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: hierarchical_blf, gains: <this mapping>}
{A: 13.527614008108579, B: 8.494766547317457, kp: 14.435053489874653, kd: 9.100339076616956, xy_levels: true}
