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
# The sim-B RL baselines (fcvp_rl.finetune), from the shipped vision policy's weights in
# the frozen-encoder mode (the PointNet++ runs in the env, the heads learn): per stage a
# horizon, a validation schedule of training bodies (4 regions x bodies x garments = 16
# episodes, one round) and fcvp_rl.algos.sac.SACConfig fields. The fine-tuning stops
# when 3 validations in a row (every 5000 frames) do not beat the best, or at 30000
# frames: 200 sim-B episodes of 150 steps (the paper's RL baselines used ~8000 per region).
multimodal:
  pretrain: &cpu_pretrain  # sim A, training bodies
    horizon: 150
    validation: &cpu_validation {bodies: [30, 35], garments: [gown, cardigan_2], horizon: 150}
    sac: &cpu_sac
      total_frames: 10000
      frames_per_batch: 800      # 50 steps x 16 envs
      init_random_frames: 0      # the head starts as pi_v: no uniform warm-up data
      batch_size: 256
      updates_per_batch: 200     # update-to-data ratio 0.25
      critic_warmup: 1600        # 8 batches: the fresh critics learn before the pretrained actor moves
      bc_weight: 2.0             # anchor: -log-likelihood of pi_v's action (a zero residual), fcvp_rl.finetune
      buffer_size: 100000
      alpha_init: 0.01           # the rewards are ~0.1-0.5 per step
      lr_actor: 1.0e-4
      eval_every: 5000
      patience: 3
      checkpoint_every: 5000
      logger: csv
  finetune: &cpu_finetune  # sim B, training bodies
    horizon: 150
    validation: *cpu_validation
    sac:
      <<: *cpu_sac
      total_frames: 30000
force_residual:
  finetune: *cpu_finetune
multimodal_safe_rl:
  pretrain:
    horizon: 150
    validation: *cpu_validation
    sac:
      <<: *cpu_sac
      cost_limit: 0.02           # N of violation per step: discounted, 2. (At 0.25, i.e. 25, the cost
                                 # critic's estimate, 1-10 on training bodies, never exceeded it: the
                                 # multiplier decayed to 0.07 and the constraint never acted.)
  finetune:
    horizon: 150
    validation: *cpu_validation
    sac:
      <<: *cpu_sac
      total_frames: 30000
      cost_limit: 0.02
# fcvp-rl figure at this scale: train every part first (true), or use the committed checkpoints
figure:
  train: false
