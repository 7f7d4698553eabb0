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
# The sim-B RL baselines at the paper's budget: ~8000 sim-B trajectories per region of 150
# steps, 4 regions: 4.8M frames, stopped earlier when validation stops improving (10 in
# a row, every 100k frames). Sim-A pretraining: 1M frames. (fcvp_rl.finetune)
multimodal:
  pretrain: &paper_pretrain
    horizon: 150
    validation: &paper_validation {bodies: [30, 31, 32, 33, 34, 35], garments: [gown, cardigan_1, cardigan_2, cardigan_3, cardigan_4], horizon: 150}
    sac: &paper_sac
      total_frames: 1000000
      frames_per_batch: 2400
      init_random_frames: 0
      batch_size: 256
      updates_per_batch: 600
      critic_warmup: 5000
      bc_weight: 0.0             # plain SAC: the budget is large enough to learn without an anchor
      buffer_size: 1000000
      storage: memmap
      alpha_init: 0.01
      lr_actor: 1.0e-4
      eval_every: 100000
      patience: 10
      checkpoint_every: 100000
      logger: csv
  finetune: &paper_finetune
    horizon: 150
    validation: *paper_validation
    sac:
      <<: *paper_sac
      total_frames: 4800000
force_residual:
  finetune: *paper_finetune
multimodal_safe_rl:
  pretrain:
    horizon: 150
    validation: *paper_validation
    sac:
      <<: *paper_sac
      cost_limit: 0.02           # N per step, as at cpu scale
  finetune:
    horizon: 150
    validation: *paper_validation
    sac:
      <<: *paper_sac
      total_frames: 4800000
      cost_limit: 0.02           # N per step, as at cpu scale
# fcvp-rl figure at this scale: train every part first (true), or use the committed checkpoints
figure:
  train: true
