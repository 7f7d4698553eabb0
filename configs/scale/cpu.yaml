# cpu: a 2-core machine; vision policy training within ~90 minutes.
name: cpu
vision_only:
  horizon: 80             # DAgger rollouts: the teacher dresses in ~25 steps, then holds
  dagger:                 # fcvp_rl.algos.dagger.DAggerConfig
    iterations: 16
    steps_per_iteration: 80   # one episode per slot per round (16 slots)
    beta0: 1.0            # round 0 executes the teacher only
    beta_decay: 0.6       # then the student takes over: beta = 0.6^round
    updates_per_iteration: 250
    batch_size: 64
    lr: 3.0e-4
    grad_clip: 1.0
    buffer_size: 50000
    eval_every: 4
    logger: csv
  validation:             # best-checkpoint selection, on training bodies
    size: cpu             # 60 episodes: training bodies 0, 18, 35 x 5 garments x 4 regions
    horizon: 150
  sac:                    # SAC fine-tuning after DAgger; total_frames 0 skips it
    total_frames: 0
force_model:              # fcvp_rl.algos.force_model.ForceTrainConfig; data: fcvp-rl collect size=cpu (180 trajectories)
  epochs: 30              # passes over the ~21k training rows (140 trajectories x 150 steps)
  batch_size: 64
  lr: 3.0e-4
  grad_clip: 1.0
  patience: 5             # epochs without a better validation L1 (bodies 30, 35) before stopping
  updates_per_epoch: 0    # one pass
  eval_batch_size: 256
  cache_geometry: true    # encoder sampling/neighbours once per row (~6 kB a row)
  logger: csv
