# paper: the prior work's budgets, for GPU machines and clusters (not run here).
name: paper
vision_only:
  horizon: 150
  dagger:
    iterations: 50
    steps_per_iteration: 150
    beta0: 1.0
    beta_decay: 0.8
    updates_per_iteration: 2000
    batch_size: 256
    lr: 3.0e-4
    grad_clip: 1.0
    buffer_size: 1000000
    eval_every: 5
    logger: csv
  validation:
    size: cpu
    horizon: 150
  sac:
    total_frames: 0
force_model:              # fcvp_rl.algos.force_model.ForceTrainConfig; data: fcvp-rl collect size=paper (720 trajectories)
  epochs: 200
  batch_size: 256
  lr: 3.0e-4
  grad_clip: 1.0
  patience: 20
  updates_per_epoch: 0
  eval_batch_size: 512
  cache_geometry: true
  logger: csv
# fcvp-rl figure at this scale: train every part first (true), or use the committed checkpoints
figure:
  train: true
