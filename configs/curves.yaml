# fcvp-rl curves: a head's learning curves over its training seeds: each seed's validations
# (training bodies, the paper protocol) with their 95% intervals, against sim-B frames and
# episodes, and the Lagrange multiplier; writes curves.png and curves.csv to `out`.
#   fcvp-rl curves runs=[<run of seed 0>,<run of seed 1>,<run of seed 2>] out=<folder>
runs: []                  # run folders (fcvp-rl train's, or published ones), one per training seed, in seed order
stage: finetune           # the stage whose logs are drawn: finetune (sim B) | pretrain (sim A)
out: null                 # where the files go; null: hydra's run folder
title: null               # the figure's title; null: the out folder's name
