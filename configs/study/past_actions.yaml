# @package _global_
# The paper's past-actions ablation (its Sec. VI-B): the force model with the last M = 0,
# 1, 3 and 5 executed actions as extra input, FCVP with each, on the figure's protocol;
# the paper found little difference, the best without.
#   fcvp-rl figure +study=past_actions study.data=<a sim-B dataset> hydra.run.dir=results/past_actions_cpu
# Trains the four force models (same data, the scale's budget) into <run>/train/.
methods: [vision_only]
variants:
  fcvp_m0: {method: fcvp, parts: {force_model: force_model_m0}}
  fcvp_m1: {method: fcvp, parts: {force_model: force_model_m1}}
  fcvp_m3: {method: fcvp, parts: {force_model: force_model_m3}}
  fcvp_m5: {method: fcvp, parts: {force_model: force_model_m5}}
paper: false
study:
  name: past_actions
  data: null               # the force models' sim-B dataset; null: collected (or train=true's)
  parts:                   # part -> its fcvp-rl train-force-model overrides
    force_model_m0: [model.past_actions=0]
    force_model_m1: [model.past_actions=1]
    force_model_m3: [model.past_actions=3]
    force_model_m5: [model.past_actions=5]
  curves:
    past actions M: {x: [0, 1, 3, 5], rows: [fcvp_m0, fcvp_m1, fcvp_m3, fcvp_m5]}
  metrics: [paper.force_violation, paper.dressed_ratio, robot.force_violation, robot.dressed_ratio]
