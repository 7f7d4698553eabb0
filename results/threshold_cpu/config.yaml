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
  multimodal: results/heads_cpu/multimodal/s0/policy.pt
  force_residual: results/force_residual_cpu/policy.pt
  multimodal_safe_rl: results/heads_cpu/multimodal_safe_rl/s0/policy.pt
plugins: []
method_options: {}
variants:
  fcvp_tau4:
    method: fcvp
    env:
      tau: 4.0
  fcvp_tau55:
    method: fcvp
    env:
      tau: 5.5
  fcvp_tau7:
    method: fcvp
    env:
      tau: 7.0
  vision_only_tau4:
    method: vision_only
    env:
      tau: 4.0
  vision_only_tau55:
    method: vision_only
    env:
      tau: 5.5
  vision_only_tau7:
    method: vision_only
    env:
      tau: 7.0
  multimodal_safe_rl_tau4:
    method: multimodal_safe_rl
    env:
      tau: 4.0
  multimodal_safe_rl_tau55:
    method: multimodal_safe_rl
    env:
      tau: 5.5
  multimodal_safe_rl_tau7:
    method: multimodal_safe_rl
    env:
      tau: 7.0
  fcvp_over_safe_rl_tau4:
    method: fcvp
    env:
      tau: 4.0
    parts:
      proposal_path: multimodal_safe_rl
  fcvp_over_safe_rl_tau55:
    method: fcvp
    env:
      tau: 5.5
    parts:
      proposal_path: multimodal_safe_rl
  fcvp_over_safe_rl_tau7:
    method: fcvp
    env:
      tau: 7.0
    parts:
      proposal_path: multimodal_safe_rl
  multimodal_tau4:
    method: multimodal
    env:
      tau: 4.0
  multimodal_tau55:
    method: multimodal
    env:
      tau: 5.5
  multimodal_tau7:
    method: multimodal
    env:
      tau: 7.0
  fcvp_over_multimodal_tau4:
    method: fcvp
    env:
      tau: 4.0
    parts:
      proposal_path: multimodal
  fcvp_over_multimodal_tau55:
    method: fcvp
    env:
      tau: 5.5
    parts:
      proposal_path: multimodal
  fcvp_over_multimodal_tau7:
    method: fcvp
    env:
      tau: 7.0
    parts:
      proposal_path: multimodal
study:
  name: threshold
  curves:
    FCVP, tau (N):
      x:
      - 4.0
      - 5.5
      - 7.0
      rows:
      - fcvp_tau4
      - fcvp_tau55
      - fcvp_tau7
    Vision Only, tau (N):
      x:
      - 4.0
      - 5.5
      - 7.0
      rows:
      - vision_only_tau4
      - vision_only_tau55
      - vision_only_tau7
    SAC-Lagrangian, tau (N):
      x:
      - 4.0
      - 5.5
      - 7.0
      rows:
      - multimodal_safe_rl_tau4
      - multimodal_safe_rl_tau55
      - multimodal_safe_rl_tau7
    FCVP over SAC-Lagrangian, tau (N):
      x:
      - 4.0
      - 5.5
      - 7.0
      rows:
      - fcvp_over_safe_rl_tau4
      - fcvp_over_safe_rl_tau55
      - fcvp_over_safe_rl_tau7
    Multimodal, tau (N):
      x:
      - 4.0
      - 5.5
      - 7.0
      rows:
      - multimodal_tau4
      - multimodal_tau55
      - multimodal_tau7
    FCVP over Multimodal, tau (N):
      x:
      - 4.0
      - 5.5
      - 7.0
      rows:
      - fcvp_over_multimodal_tau4
      - fcvp_over_multimodal_tau55
      - fcvp_over_multimodal_tau7
  metrics:
  - paper.force_violation
  - paper.above_tau
  - paper.dressed_ratio
  - robot.stop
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
paper: false
progress: false
