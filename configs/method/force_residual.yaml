# Force Residual Policy: a residual SAC head on the vision feature, the wrist force history
# and pi_v's action, trained in sim B on top of the frozen vision policy; the env executes
# clip(pi_v's mode + residual_scale * delta, -1, 1) (fcvp_rl.baselines.sim_b_heads; budgets below).
#   fcvp-rl train method=force_residual env=sim_b method.policy_path=results/vision_only_cpu/policy.pt
name: force_residual
policy_path: null         # the vision policy pi_v (policy.pt of fcvp-rl train method=vision_only)
checkpoint_path: null     # acting: the trained residual head (policy.pt of fcvp-rl train method=force_residual)
residual_scale: 0.5       # the residual's reach per action component
head:                     # training: fcvp_rl.models.heads.HeadConfig
  hidden: [256, 256]
  force_scale: 5.0        # N
  init_scale: 0.1         # the residual's initial spread (before the tanh)
# Budgets (fcvp-rl train method=force_residual scale=<name>; a stage is skipped at sac.total_frames 0):
# per stage a horizon, a validation schedule of training bodies (every region x bodies x
# garments; best head, early stopping) and fcvp_rl.algos.sac.SACConfig fields.
# cpu: from the shipped vision policy's weights, fine-tuning stops by the convergence rule
# (docs/training.md: 3 validations in a row, every 20000 frames, none above the last
# improvement's 95% interval) or at the 300000-frame cap (about 2000 sim-B episodes; the
# paper's RL baselines used ~8000 per region). The anchor's loss (mse), the temperature
# bound (and the multiplier) are the configuration that validated best on training bodies
# (the head's card); the shipped cpu heads of results/ were trained before, with nll. paper: ~8000
# sim-B trajectories per region, 4.8M frames, stopped earlier after 10 validations
# without a better one (every 100k frames); sim-A pretraining 1M frames.
budgets:
  smoke:
    finetune:               # sim B
      horizon: 10
      validation: {bodies: [30], garments: [gown], horizon: 5}
      sac:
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
  cpu:
    finetune:               # sim B
      horizon: 150
      validation: {bodies: [30, 35], garments: [gown, cardigan_2], horizon: 150}
      sac:
        total_frames: 300000       # the frame cap: the convergence rule stops it first (docs/training.md)
        frames_per_batch: 800      # 50 steps x 16 envs
        collector_workers: 2       # two env processes of 8 slots: 1.34x the frames/s of one (bench/collect.py)
        init_random_frames: 0      # the head starts as pi_v: no uniform warm-up data
        batch_size: 256
        updates_per_batch: 200     # update-to-data ratio 0.25
        critic_warmup: 1600        # 8 batches: the fresh critics learn before the pretrained actor moves
        bc_weight: 2.0             # anchor to pi_v's action (a zero residual), by bc_loss
        bc_loss: mse               # TD3+BC's squared distance: leaves the scale to alpha (nll pins it at
                                   # its floor and the head stays at pi_v: chosen on validation, its card)
        max_alpha: 0.1             # bounds the temperature (the anchor keeps the entropy under target)
        buffer_size: 100000
        alpha_init: 0.01           # the rewards are ~0.1-0.5 per step
        lr_actor: 1.0e-4
        eval_every: 20000
        patience: 3
        checkpoint_every: 10000
        snapshot_frames: [16000]   # the head at FCVP's cpu sim-B data in env steps (the figure's equal-data row)
        logger: csv
  paper:
    finetune:               # sim B
      horizon: 150
      validation: {bodies: [30, 31, 32, 33, 34, 35], garments: [gown, cardigan_1, cardigan_2, cardigan_3, cardigan_4], horizon: 150}
      sac:
        total_frames: 4800000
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
