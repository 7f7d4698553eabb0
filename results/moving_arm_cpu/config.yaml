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
  arm_view: full
  motion: none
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
  multimodal_safe_rl: results/heads_cpu/multimodal_safe_rl/s0/policy.pt
plugins: []
method_options: {}
variants:
  fcvp_none:
    method: fcvp
    env:
      arm_view: partial
  fcvp_drift:
    method: fcvp
    env:
      arm_view: partial
      motion: drift
  fcvp_lift:
    method: fcvp
    env:
      arm_view: partial
      motion: lift
  fcvp_tremor:
    method: fcvp
    env:
      arm_view: partial
      motion: tremor
  fcvp_moving_none:
    method: fcvp
    parts:
      force_model: force_model_moving
    env:
      arm_view: partial
  fcvp_moving_drift:
    method: fcvp
    parts:
      force_model: force_model_moving
    env:
      arm_view: partial
      motion: drift
  fcvp_moving_lift:
    method: fcvp
    parts:
      force_model: force_model_moving
    env:
      arm_view: partial
      motion: lift
  fcvp_moving_tremor:
    method: fcvp
    parts:
      force_model: force_model_moving
    env:
      arm_view: partial
      motion: tremor
  vision_only_none:
    method: vision_only
    env:
      arm_view: partial
  vision_only_drift:
    method: vision_only
    env:
      arm_view: partial
      motion: drift
  vision_only_lift:
    method: vision_only
    env:
      arm_view: partial
      motion: lift
  vision_only_tremor:
    method: vision_only
    env:
      arm_view: partial
      motion: tremor
  multimodal_safe_rl_none:
    method: multimodal_safe_rl
    env:
      arm_view: partial
  multimodal_safe_rl_drift:
    method: multimodal_safe_rl
    env:
      arm_view: partial
      motion: drift
  multimodal_safe_rl_lift:
    method: multimodal_safe_rl
    env:
      arm_view: partial
      motion: lift
  multimodal_safe_rl_tremor:
    method: multimodal_safe_rl
    env:
      arm_view: partial
      motion: tremor
study:
  name: moving_arm
  collect:
  - +env.motion=drift
  - +env.arm_view=partial
  parts:
    force_model_moving: []
  curves:
    FCVP (still-arm model):
      x:
      - none
      - drift
      - lift
      - tremor
      rows:
      - fcvp_none
      - fcvp_drift
      - fcvp_lift
      - fcvp_tremor
    FCVP (moving-arm model):
      x:
      - none
      - drift
      - lift
      - tremor
      rows:
      - fcvp_moving_none
      - fcvp_moving_drift
      - fcvp_moving_lift
      - fcvp_moving_tremor
    Vision Only:
      x:
      - none
      - drift
      - lift
      - tremor
      rows:
      - vision_only_none
      - vision_only_drift
      - vision_only_lift
      - vision_only_tremor
    SAC-Lagrangian:
      x:
      - none
      - drift
      - lift
      - tremor
      rows:
      - multimodal_safe_rl_none
      - multimodal_safe_rl_drift
      - multimodal_safe_rl_lift
      - multimodal_safe_rl_tremor
  metrics:
  - paper.force_violation
  - paper.dressed_ratio
  - robot.force_violation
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
