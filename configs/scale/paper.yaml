# paper: the prior work's budgets, for GPU machines and clusters (not run here).
# A scale names a column of budgets: each trained thing keeps its own, per scale, beside
# its config (`budgets.paper` of configs/method/<name>.yaml and of configs/force_model.yaml).
# (`size` in eval, collect and figure is a schedule's size, smoke | cpu | paper: how many
# episodes; the figure's defaults to its scale's name.)
name: paper
# fcvp-rl figure at this scale: train every part first (true), or use the committed checkpoints
figure:
  train: true
