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
  fcvp_m0:
    method: fcvp
    parts:
      force_model: force_model_m0
  fcvp_m1:
    method: fcvp
    parts:
      force_model: force_model_m1
  fcvp_m3:
    method: fcvp
    parts:
      force_model: force_model_m3
  fcvp_m5:
    method: fcvp
    parts:
      force_model: force_model_m5
study:
  name: past_actions
  data: /work/data/sim_b_cpu
  parts:
    force_model_m0:
    - model.past_actions=0
    force_model_m1:
    - model.past_actions=1
    force_model_m3:
    - model.past_actions=3
    force_model_m5:
    - model.past_actions=5
  curves:
    past actions M:
      x:
      - 0
      - 1
      - 3
      - 5
      rows:
      - fcvp_m0
      - fcvp_m1
      - fcvp_m3
      - fcvp_m5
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
