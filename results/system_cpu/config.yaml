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
methods:
- fcvp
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
  fcvp_k16:
    method: fcvp
    num_candidates: 16
  fcvp_k256:
    method: fcvp
    num_candidates: 256
  fcvp_k1024:
    method: fcvp
    num_candidates: 1024
  fcvp_margin_05:
    method: fcvp
    margin: 0.5
  fcvp_margin_1:
    method: fcvp
    margin: 1.0
study:
  name: system
  curves:
    K:
      x:
      - 16
      - 64
      - 256
      - 1024
      rows:
      - fcvp_k16
      - fcvp
      - fcvp_k256
      - fcvp_k1024
    margin (N):
      x:
      - 0.0
      - 0.5
      - 1.0
      rows:
      - fcvp
      - fcvp_margin_05
      - fcvp_margin_1
  metrics:
  - fcvp.infeasible_ratio
  - fcvp.decision_time_s
  - paper.force_violation
  - paper.dressed_ratio
stage_overrides: []
resume: true
stage_launcher:
  cluster: null
  parameters: {}
split: heldout
size: null
num_envs: 16
seed: 0
seeds: null
paper: false
progress: false
