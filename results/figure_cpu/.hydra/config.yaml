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
- vision_only
- vision_random
- force_only
- multimodal
- force_residual
- multimodal_safe_rl
- fcvp_oracle
train: ${scale.figure.train}
checkpoints:
  vision_only: results/vision_only_cpu/policy.pt
  force_model:
  - results/fcvp_cpu/force_model/force_model.pt
  - results/fcvp_cpu/force_model_s1/force_model.pt
  - results/fcvp_cpu/force_model_s2/force_model.pt
  multimodal: results/multimodal_cpu/policy.pt
  force_residual: results/force_residual_cpu/policy.pt
  multimodal_safe_rl:
  - results/heads_cpu/multimodal_safe_rl/s0/policy.pt
  - results/heads_cpu/multimodal_safe_rl/s1/policy.pt
  - results/heads_cpu/multimodal_safe_rl/s2/policy.pt
  multimodal_safe_rl_16k:
  - results/heads_cpu/multimodal_safe_rl/s0/snapshots/frames_16000.pt
  - results/heads_cpu/multimodal_safe_rl/s1/snapshots/frames_16000.pt
  - results/heads_cpu/multimodal_safe_rl/s2/snapshots/frames_16000.pt
  force_model_ee: results/force_model_ee_cpu/force_model.pt
plugins: []
method_options:
  fcvp_oracle:
    num_candidates: 3
variants:
  fcvp_h3:
    method: fcvp
    force_model_path: results/force_model_h3_cpu/force_model.pt
  fcvp_delta:
    method: fcvp
    force_model_path: results/force_model_delta_cpu/force_model.pt
  multimodal_safe_rl_16k:
    method: multimodal_safe_rl
    parts:
      checkpoint_path: multimodal_safe_rl_16k
  fcvp_over_safe_rl:
    method: fcvp
    parts:
      proposal_path: multimodal_safe_rl
  fcvp_ee:
    method: fcvp
    tau: 3.8008
    parts:
      force_model_path: force_model_ee
study: null
stage_overrides: []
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
- 1
- 2
paper: true
progress: false
