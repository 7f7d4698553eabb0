# smoke: every stage runs on a tiny budget (CI; seconds to minutes).
name: smoke
vision_only:
  horizon: 20             # DAgger rollouts' horizon (evaluation keeps the env's)
  dagger:                 # fcvp_rl.algos.dagger.DAggerConfig
    iterations: 2
    steps_per_iteration: 5
    beta0: 1.0
    beta_decay: 0.5
    updates_per_iteration: 3
    batch_size: 8
    lr: 3.0e-4
    grad_clip: 1.0
    buffer_size: 1000
    eval_every: 1
    logger: csv
  validation:             # best-checkpoint selection, on training bodies
    size: smoke           # fcvp_rl.splits sizes: smoke (4 episodes), cpu, paper
    horizon: 10
  sac:                    # fcvp_rl.algos.sac.SACConfig fields (+ frozen_encoder); total_frames 0 skips it
    frozen_encoder: true  # train the actor's output layer and a critic on its gripper feature
    total_frames: 20
    frames_per_batch: 10
    init_random_frames: 10
    batch_size: 8
    updates_per_batch: 2
    buffer_size: 100
    bc_weight: 0.1
    eval_every: 20
    checkpoint_every: 20
    logger: csv
force_model:              # fcvp_rl.algos.force_model.ForceTrainConfig
  epochs: 2
  batch_size: 8
  lr: 1.0e-3
  grad_clip: 1.0
  patience: 2
  updates_per_epoch: 2
  eval_batch_size: 16
  cache_geometry: true
  logger: csv
# The sim-B RL baselines (fcvp_rl.finetune): per stage a horizon, a validation schedule of
# training bodies (every region x bodies x garments) and fcvp_rl.algos.sac.SACConfig fields.
multimodal:
  pretrain: &smoke_stage   # sim A; sac.total_frames 0 skips it
    horizon: 10
    validation: {bodies: [30], garments: [gown], horizon: 5}
    sac: &smoke_sac
      total_frames: 20
      frames_per_batch: 10
      init_random_frames: 10
      batch_size: 8
      updates_per_batch: 2
      critic_warmup: 1
      bc_weight: 1.0
      buffer_size: 100
      alpha_init: 0.01
      eval_every: 20
      checkpoint_every: 20
      logger: csv
  finetune: *smoke_stage   # sim B
force_residual:
  finetune: *smoke_stage
multimodal_safe_rl:
  pretrain: &smoke_safe
    horizon: 10
    validation: {bodies: [30], garments: [gown], horizon: 5}
    sac:
      <<: *smoke_sac
      cost_limit: 0.02     # N of violation per step the multiplier holds the policy under
  finetune: *smoke_safe
# fcvp-rl figure at this scale: train every part first (true), or use the committed checkpoints
figure:
  train: true
