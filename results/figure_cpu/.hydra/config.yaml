env:
  id: Dressing-v0
  physics:
    name: sim_b
    stiffness_scale: 1.8
    density_scale: 1.5
    damping: 1.5
    friction_static: 0.8
    friction_dynamic: 0.65
    grip_stiffness: 300.0
    grip_damping: 12.0
  num_envs: 1
  garments:
  - gown
  - cardigan_1
  - cardigan_2
  - cardigan_3
  - cardigan_4
  regions:
  - 0
  - 1
  - 2
  - 3
  horizon: 150
  force_key: arm_force
  tau: 5.5
  safety_limit: 15.0
  history: 5
scale:
  name: cpu
  vision_only:
    horizon: 80
    dagger:
      iterations: 16
      steps_per_iteration: 80
      beta0: 1.0
      beta_decay: 0.6
      updates_per_iteration: 250
      batch_size: 64
      lr: 0.0003
      grad_clip: 1.0
      buffer_size: 50000
      eval_every: 4
      logger: csv
    validation:
      size: cpu
      horizon: 150
    sac:
      total_frames: 0
  force_model:
    epochs: 30
    batch_size: 64
    lr: 0.0003
    grad_clip: 1.0
    patience: 5
    updates_per_epoch: 0
    eval_batch_size: 256
    cache_geometry: true
    logger: csv
  multimodal:
    pretrain:
      horizon: 150
      validation:
        bodies:
        - 30
        - 35
        garments:
        - gown
        - cardigan_2
        horizon: 150
      sac:
        total_frames: 10000
        frames_per_batch: 800
        init_random_frames: 0
        batch_size: 256
        updates_per_batch: 200
        critic_warmup: 1600
        bc_weight: 2.0
        buffer_size: 100000
        alpha_init: 0.01
        lr_actor: 0.0001
        eval_every: 5000
        patience: 3
        checkpoint_every: 5000
        logger: csv
    finetune:
      horizon: 150
      validation:
        bodies:
        - 30
        - 35
        garments:
        - gown
        - cardigan_2
        horizon: 150
      sac:
        total_frames: 30000
        frames_per_batch: 800
        init_random_frames: 0
        batch_size: 256
        updates_per_batch: 200
        critic_warmup: 1600
        bc_weight: 2.0
        buffer_size: 100000
        alpha_init: 0.01
        lr_actor: 0.0001
        eval_every: 5000
        patience: 3
        checkpoint_every: 5000
        logger: csv
  force_residual:
    finetune:
      horizon: 150
      validation:
        bodies:
        - 30
        - 35
        garments:
        - gown
        - cardigan_2
        horizon: 150
      sac:
        total_frames: 30000
        frames_per_batch: 800
        init_random_frames: 0
        batch_size: 256
        updates_per_batch: 200
        critic_warmup: 1600
        bc_weight: 2.0
        buffer_size: 100000
        alpha_init: 0.01
        lr_actor: 0.0001
        eval_every: 5000
        patience: 3
        checkpoint_every: 5000
        logger: csv
  multimodal_safe_rl:
    pretrain:
      horizon: 150
      validation:
        bodies:
        - 30
        - 35
        garments:
        - gown
        - cardigan_2
        horizon: 150
      sac:
        total_frames: 10000
        frames_per_batch: 800
        init_random_frames: 0
        batch_size: 256
        updates_per_batch: 200
        critic_warmup: 1600
        bc_weight: 2.0
        buffer_size: 100000
        alpha_init: 0.01
        lr_actor: 0.0001
        eval_every: 5000
        patience: 3
        checkpoint_every: 5000
        logger: csv
        cost_limit: 0.02
    finetune:
      horizon: 150
      validation:
        bodies:
        - 30
        - 35
        garments:
        - gown
        - cardigan_2
        horizon: 150
      sac:
        total_frames: 30000
        frames_per_batch: 800
        init_random_frames: 0
        batch_size: 256
        updates_per_batch: 200
        critic_warmup: 1600
        bc_weight: 2.0
        buffer_size: 100000
        alpha_init: 0.01
        lr_actor: 0.0001
        eval_every: 5000
        patience: 3
        checkpoint_every: 5000
        logger: csv
        cost_limit: 0.02
  figure:
    train: false
methods:
- fcvp
- vision_only
- vision_random
- force_only
- multimodal
- force_residual
- multimodal_safe_rl
train: ${scale.figure.train}
checkpoints:
  vision_policy: results/vision_only_cpu/policy.pt
  force_model: results/fcvp_cpu/force_model/force_model.pt
  multimodal: results/multimodal_cpu/policy.pt
  force_residual: results/force_residual_cpu/policy.pt
  multimodal_safe_rl: results/multimodal_safe_rl_cpu/policy.pt
plugins: []
method_options: {}
stage_overrides: []
resume: false
split: heldout
size: null
num_envs: 16
seed: 0
seeds:
- 0
- 1
- 2
paper: true
progress: false
