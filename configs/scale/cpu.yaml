# cpu: a 2-core machine; vision policy training within ~90 minutes.
# A scale names a column of budgets: each trained thing keeps its own, per scale, beside
# its config (`budgets.cpu` of configs/method/<name>.yaml and of configs/force_model.yaml).
# (`size` in eval, collect and figure is a schedule's size, smoke | cpu | paper: how many
# episodes; the figure's defaults to its scale's name.)
name: cpu
# fcvp-rl figure at this scale: train every part first (true), or use the committed checkpoints
figure:
  train: false
