# Multimodal Safe RL: SAC-Lagrangian (fcvp_rl.algos.sac_lagrangian) on the vision feature and
# the wrist force history, cost = the env's force violation max(0, f - tau); pretrained in
# sim A, fine-tuned in sim B (fcvp_rl.baselines.sim_b_heads; budgets and cost limit below).
#   fcvp-rl train method=multimodal_safe_rl env=sim_b method.policy_path=results/vision_only_cpu/policy.pt
name: multimodal_safe_rl
policy_path: null         # the vision policy pi_v (policy.pt of fcvp-rl train method=vision_only)
checkpoint_path: null     # acting: the trained head (policy.pt of fcvp-rl train method=multimodal_safe_rl)
head:                     # training: fcvp_rl.models.heads.HeadConfig
  hidden: [256, 256]
  force_scale: 5.0        # N
# Budgets (fcvp-rl train method=multimodal_safe_rl scale=<name>; a stage is skipped at sac.total_frames 0):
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
    pretrain:               # sim A
      horizon: 10
      validation: &smoke_validation {bodies: [30], garments: [gown], horizon: 5}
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
        cost_limit: 0.02           # N of violation per step the multiplier holds the policy under
    finetune:               # sim B
      horizon: 10
      validation: *smoke_validation
      sac: *smoke_sac
  cpu:
    pretrain:               # sim A
      horizon: 150
      validation: &cpu_validation {bodies: [30, 35], garments: [gown, cardigan_2], horizon: 150}
      sac: &cpu_sac
        total_frames: 10000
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
        eval_every: 5000
        patience: 3
        checkpoint_every: 5000
        logger: csv
        multiplier: pid            # PID Lagrangian (Stooke et al. 2020): the gradient one grew
        pid_kp: 0.1                # without bound and the head stopped dressing (its card)
        pid_ki: 5.0e-5
        pid_kd: 0.01
        cost_limit: 0.02           # N of violation per step: discounted, 2. (At 0.25, i.e. 25, the cost
                                   # critic's estimate, 1-10 on training bodies, never exceeded it: the
                                   # multiplier decayed to 0.07 and the constraint never acted.)
    finetune:               # sim B
      horizon: 150
      validation: *cpu_validation
      sac:
        <<: *cpu_sac
        total_frames: 300000       # the frame cap: the convergence rule stops it first (docs/training.md)
        eval_every: 20000
        checkpoint_every: 10000
        snapshot_frames: [16000]   # the head at FCVP's cpu sim-B data in env steps (the figure's equal-data row)
  paper:
    pretrain:               # sim A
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
        cost_limit: 0.02           # N per step, as at cpu scale
    finetune:               # sim B
      horizon: 150
      validation: *paper_validation
      sac:
        <<: *paper_sac
        total_frames: 4800000
