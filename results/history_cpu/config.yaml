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
  history: 7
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
  fcvp_n3:
    method: fcvp
    parts:
      force_model: force_model_n3
  fcvp_n5:
    method: fcvp
    parts:
      force_model: force_model_n5
  fcvp_n7:
    method: fcvp
    parts:
      force_model: force_model_n7
study:
  name: history
  data: /work/data/sim_b_cpu
  parts:
    force_model_n3:
    - model.history=3
    force_model_n5:
    - model.history=5
    force_model_n7:
    - model.history=7
  curves:
    force history N:
      x:
      - 3
      - 5
      - 7
      rows:
      - fcvp_n3
      - fcvp_n5
      - fcvp_n7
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
