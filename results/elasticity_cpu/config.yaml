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
  figure:
    train: false
methods: []
train: false
checkpoints:
  vision_only: results/vision_only_cpu/policy.pt
  force_model: results/fcvp_cpu/force_model/force_model.pt
  multimodal: results/multimodal_cpu/policy.pt
  force_residual: results/force_residual_cpu/policy.pt
  multimodal_safe_rl: results/multimodal_safe_rl_cpu/policy.pt
plugins: []
method_options: {}
variants:
  fcvp_seen:
    method: fcvp
    parts:
      force_model: force_model_elastic
    elastic_scales:
    - 0.3
    - 0.3245
    - 0.3735
    - 0.398
    - 0.4224
    - 0.4469
    - 0.4959
    - 0.5204
    - 0.5449
    - 0.5694
    - 0.6184
    - 0.6429
    - 0.6673
    - 0.6918
    - 0.7408
    - 0.7653
    - 0.7898
    - 0.8143
    - 0.8633
    - 0.8878
    - 0.9122
    - 0.9367
    - 0.9857
    - 1.0102
    - 1.0347
    - 1.0592
    - 1.1082
    - 1.1327
    - 1.1571
    - 1.1816
    - 1.2306
    - 1.2551
    - 1.2796
    - 1.3041
    - 1.3531
    - 1.3776
    - 1.402
    - 1.4265
    - 1.4755
    - 1.5
  fcvp_unseen:
    method: fcvp
    parts:
      force_model: force_model_elastic
    elastic_scales:
    - 0.349
    - 0.4714
    - 0.5939
    - 0.7163
    - 0.8388
    - 0.9612
    - 1.0837
    - 1.2061
    - 1.3286
    - 1.451
  vision_only_seen:
    method: vision_only
    elastic_scales:
    - 0.3
    - 0.3245
    - 0.3735
    - 0.398
    - 0.4224
    - 0.4469
    - 0.4959
    - 0.5204
    - 0.5449
    - 0.5694
    - 0.6184
    - 0.6429
    - 0.6673
    - 0.6918
    - 0.7408
    - 0.7653
    - 0.7898
    - 0.8143
    - 0.8633
    - 0.8878
    - 0.9122
    - 0.9367
    - 0.9857
    - 1.0102
    - 1.0347
    - 1.0592
    - 1.1082
    - 1.1327
    - 1.1571
    - 1.1816
    - 1.2306
    - 1.2551
    - 1.2796
    - 1.3041
    - 1.3531
    - 1.3776
    - 1.402
    - 1.4265
    - 1.4755
    - 1.5
  vision_only_unseen:
    method: vision_only
    elastic_scales:
    - 0.349
    - 0.4714
    - 0.5939
    - 0.7163
    - 0.8388
    - 0.9612
    - 1.0837
    - 1.2061
    - 1.3286
    - 1.451
study:
  name: elasticity
  seen:
  - 0.3
  - 0.3245
  - 0.3735
  - 0.398
  - 0.4224
  - 0.4469
  - 0.4959
  - 0.5204
  - 0.5449
  - 0.5694
  - 0.6184
  - 0.6429
  - 0.6673
  - 0.6918
  - 0.7408
  - 0.7653
  - 0.7898
  - 0.8143
  - 0.8633
  - 0.8878
  - 0.9122
  - 0.9367
  - 0.9857
  - 1.0102
  - 1.0347
  - 1.0592
  - 1.1082
  - 1.1327
  - 1.1571
  - 1.1816
  - 1.2306
  - 1.2551
  - 1.2796
  - 1.3041
  - 1.3531
  - 1.3776
  - 1.402
  - 1.4265
  - 1.4755
  - 1.5
  unseen:
  - 0.349
  - 0.4714
  - 0.5939
  - 0.7163
  - 0.8388
  - 0.9612
  - 1.0837
  - 1.2061
  - 1.3286
  - 1.451
  collect:
  - elastic_scales=[0.3, 0.3245, 0.3735, 0.398, 0.4224, 0.4469, 0.4959, 0.5204, 0.5449,
    0.5694, 0.6184, 0.6429, 0.6673, 0.6918, 0.7408, 0.7653, 0.7898, 0.8143, 0.8633,
    0.8878, 0.9122, 0.9367, 0.9857, 1.0102, 1.0347, 1.0592, 1.1082, 1.1327, 1.1571,
    1.1816, 1.2306, 1.2551, 1.2796, 1.3041, 1.3531, 1.3776, 1.402, 1.4265, 1.4755,
    1.5]
  parts:
    force_model_elastic: []
  curves:
    FCVP:
      x:
      - seen
      - unseen
      rows:
      - fcvp_seen
      - fcvp_unseen
    Vision Only:
      x:
      - seen
      - unseen
      rows:
      - vision_only_seen
      - vision_only_unseen
  metrics:
  - paper.force_violation
  - paper.dressed_ratio
  - robot.force_violation
  - robot.dressed_ratio
stage_overrides:
- budgets.cpu.epochs=6
resume: true
stage_launcher:
  cluster: null
  parameters: {}
split: heldout
size: null
num_envs: 16
seed: 0
seeds:
- 0
paper: false
progress: false
