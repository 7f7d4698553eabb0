# @package _global_
# The paper's force-history ablation (its Sec. VI-B): the force model with N = 3, 5 and 7
# wrist readings, FCVP with each, on the figure's protocol; the paper found that a longer
# history lowers the violation and the dressed ratio.
#   fcvp-rl figure +study=history study.data=<a sim-B dataset> hydra.run.dir=results/history_cpu
# Trains the three force models (same data, the scale's budget; a dataset of another N is
# rebuilt from its readings) into <run>/train/; the env keeps 7 readings and each model
# reads its last N.
methods: [vision_only]
env:
  history: 7
variants:
  fcvp_n3: {method: fcvp, parts: {force_model: force_model_n3}}
  fcvp_n5: {method: fcvp, parts: {force_model: force_model_n5}}
  fcvp_n7: {method: fcvp, parts: {force_model: force_model_n7}}
paper: false
study:
  name: history
  data: null               # the force models' sim-B dataset; null: collected (or train=true's)
  parts:                   # part -> its fcvp-rl train-force-model overrides
    force_model_n3: [model.history=3]
    force_model_n5: [model.history=5]
    force_model_n7: [model.history=7]
  curves:
    force history N: {x: [3, 5, 7], rows: [fcvp_n3, fcvp_n5, fcvp_n7]}
  metrics: [paper.force_violation, paper.dressed_ratio, robot.force_violation, robot.dressed_ratio]
