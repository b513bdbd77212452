# Tuned gains of hierarchical_blf: trial 19 of tune 'bench_paper' (mean position_error_rms_m 0.2533 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_paper.yaml --out runs/tune_bench/paper --jobs 2 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=hierarchical_blf --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: hierarchical_blf, gains: <this mapping>}
{A: 4.049060809863604, B: 4.133359830235088, kp: 8.122985235369319, kd: 2.3901311618051073}
