# Tuned gains of hierarchical_blf: trial 21 of tune 'bench_hummingbird_paper' (mean position_error_rms_m 9.491 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_hummingbird_paper.yaml --out runs/tune_bench/hummingbird/paper --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=hierarchical_blf --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: hierarchical_blf, gains: <this mapping>}
A: [13.077102808350237, 13.077102808350237, 9.77637087718735]
B: [4.316568622445269, 4.316568622445269, 3.227043205847405]
kp: [3.312541898202631, 3.312541898202631, 1.8513717871534052]
kd: [9.836851320619413, 9.836851320619413, 7.353976502556677]
