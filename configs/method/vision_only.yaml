# The vision policy pi_v: a segmentation PointNet++ actor read at the gripper point
# (TanhNormal over the 6D action), trained in sim A. On a CPU: DAgger from the scripted
# privileged teacher, then (budget permitting) SAC fine-tuning with a BC term.
name: vision_only
net:                      # fcvp_rl.models.policies.PolicyConfig: the actor and critic the trainer builds
  preset: cpu             # PointNet++ widths: cpu (narrow) or paper (the prior work's)
  min_scale: 0.01         # floor of the action scale
  init_scale: 0.3         # the scale an untrained actor starts near
  critic: latent          # SAC critic: latent (action on the cloud latent), pointwise, privileged (sim A only)
  critic_latent: 256
  critic_hidden: [256, 256]
# Acting (fcvp-rl eval method=vision_only): the trained actor, executed in its mode.
policy_path: null         # a policy checkpoint: policy.pt of fcvp-rl train (e.g. results/vision_only_cpu/policy.pt)
# Budgets (fcvp-rl train method=vision_only env=sim_a scale=<name>): DAgger rounds, the
# validation schedule of training bodies (best checkpoint), then SAC (total_frames 0 skips it).
budgets:
  smoke:                  # tiny (CI)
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
      size: smoke           # fcvp_rl.engine.splits sizes: smoke (4 episodes), cpu, paper
      horizon: 10
    sac:                    # fcvp_rl.algos.sac.SACConfig fields (+ frozen_encoder, shared_encoder, store_geometry); total_frames 0 skips it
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
  cpu:                  # a 2-core machine, ~40 min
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
  paper:                  # the prior work's, for GPU machines and clusters (not run here)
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
