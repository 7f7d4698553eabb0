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
  force_model: results/data_efficiency_cpu/train/force_model_t35/force_model.pt
  multimodal: results/multimodal_cpu/policy.pt
  force_residual: results/force_residual_cpu/policy.pt
  multimodal_safe_rl: results/multimodal_safe_rl_cpu/policy.pt
plugins: []
method_options: {}
variants:
  fcvp_t35_m0:
    method: fcvp
  fcvp_t35_m05:
    method: fcvp
    margin: 0.5
  fcvp_t35_m1:
    method: fcvp
    margin: 1.0
  fcvp_t35_m15:
    method: fcvp
    margin: 1.5
  fcvp_t35_m2:
    method: fcvp
    margin: 2.0
  fcvp_t35_m3:
    method: fcvp
    margin: 3.0
  multimodal_safe_rl_mse_e200:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_200.pt
study:
  name: margin_tuning
  curves:
    margin (N):
      x:
      - 0.0
      - 0.5
      - 1.0
      - 1.5
      - 2.0
      - 3.0
      rows:
      - fcvp_t35_m0
      - fcvp_t35_m05
      - fcvp_t35_m1
      - fcvp_t35_m15
      - fcvp_t35_m2
      - fcvp_t35_m3
    SAC-Lagrangian (sim-B episodes):
      x:
      - 200
      rows:
      - multimodal_safe_rl_mse_e200
  metrics:
  - paper.force_violation
  - paper.dressed_ratio
  - paper.success
  - robot.success
stage_overrides: []
resume: true
stage_launcher:
  cluster: null
  parameters: {}
split: train
size: null
num_envs: 16
seed: 0
seeds:
- 0
paper: false
progress: false
