# smoke: every stage on a tiny budget (CI; seconds to minutes).
# A scale names a column of budgets: each trained thing keeps its own, per scale, beside
# its config (`budgets.smoke` of configs/method/<name>.yaml and of configs/force_model.yaml).
# (`size` in eval, collect and figure is a schedule's size, smoke | cpu | paper: how many
# episodes; the figure's defaults to its scale's name.)
name: smoke
# fcvp-rl figure at this scale: train every part first (true), or use the committed checkpoints
figure:
  train: true
