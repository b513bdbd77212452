# Tuned gains of hierarchical_blf: trial 18 of tune 'bench_px4_quadx_paper' (mean position_error_rms_m 1.019 on
# 2 scenario(s) x 2 training seed(s)).
# Made by: python -m quadmj.tune tunes/bench_px4_quadx_paper.yaml --out runs/tune_bench/px4_quadx/paper --jobs 1 --no-progress
# A controller.gains mapping (the gains that differ from the controller's defaults). Use:
#   quadmj SCENARIO --set controller.name=hierarchical_blf --set "controller.gains=$(cat best.yaml)"
# or, in a scenario file: controller: {name: hierarchical_blf, gains: <this mapping>}
A: [6.256998959361009, 6.256998959361009, 13.56276394974905]
B: [0.9003888465246054, 0.9003888465246054, 1.951696247308816]
kp: [2.523921756175055, 2.523921756175055, 11.858783166957348]
kd: [14.054552008249752, 14.054552008249752, 30.46485584310048]
