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
- multimodal
- force_residual
- multimodal_safe_rl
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
  fcvp_t5:
    method: fcvp
    parts:
      force_model: force_model_t5
  fcvp_t10:
    method: fcvp
    parts:
      force_model: force_model_t10
  fcvp_t20:
    method: fcvp
    parts:
      force_model: force_model_t20
  fcvp_t35:
    method: fcvp
    parts:
      force_model: force_model_t35
  fcvp_t35_m2:
    method: fcvp
    margin: 2.0
    parts:
      force_model: force_model_t35
  fcvp_t35_s1:
    method: fcvp
    parts:
      force_model: force_model_t35_s1
  fcvp_t35_m2_s1:
    method: fcvp
    margin: 2.0
    parts:
      force_model: force_model_t35_s1
  multimodal_e100:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal/episodes_100.pt
  multimodal_e200:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal/episodes_200.pt
  multimodal_e400:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal/episodes_400.pt
  multimodal_e800:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal/episodes_800.pt
  force_residual_e100:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual/episodes_100.pt
  force_residual_e200:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual/episodes_200.pt
  force_residual_e400:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual/episodes_400.pt
  force_residual_e800:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual/episodes_800.pt
  force_residual_mse_e100:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_100.pt
  force_residual_mse_e200:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_200.pt
  force_residual_mse_e400:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_400.pt
  force_residual_mse_e800:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_800.pt
  force_residual_mse_e1600:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_1600.pt
  force_residual_mse_e2000:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_2000.pt
  force_residual_mse_reach1_e100:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_100.pt
  force_residual_mse_reach1_e200:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_200.pt
  force_residual_mse_reach1_e400:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_400.pt
  force_residual_mse_reach1_e800:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_800.pt
  force_residual_mse_reach1_e1600:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_1600.pt
  force_residual_mse_reach1_e2000:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_2000.pt
  force_residual_mse_reach1_bc8_e100:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1_bc8/episodes_100.pt
  force_residual_mse_reach1_bc8_e200:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1_bc8/episodes_200.pt
  force_residual_mse_reach1_bc8_e400:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1_bc8/episodes_400.pt
  force_residual_mse_reach1_bc8_e800:
    method: force_residual
    residual_scale: 1.0
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1_bc8/episodes_800.pt
  force_residual_mse_bc05_e100:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_bc05/episodes_100.pt
  force_residual_mse_bc05_e200:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_bc05/episodes_200.pt
  force_residual_mse_bc05_e400:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_bc05/episodes_400.pt
  force_residual_mse_bc05_e800:
    method: force_residual
    checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_bc05/episodes_800.pt
  multimodal_safe_rl_e100:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl/episodes_100.pt
  multimodal_safe_rl_e200:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl/episodes_200.pt
  multimodal_safe_rl_e400:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl/episodes_400.pt
  multimodal_mse_e100:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_100.pt
  multimodal_mse_e200:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_200.pt
  multimodal_mse_e400:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_400.pt
  multimodal_mse_e800:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_800.pt
  multimodal_mse_e1600:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_1600.pt
  multimodal_mse_e2000:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_2000.pt
  multimodal_safe_rl_mse_e100:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_100.pt
  multimodal_safe_rl_mse_e200:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_200.pt
  multimodal_safe_rl_mse_e400:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_400.pt
  multimodal_safe_rl_mse_e800:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_800.pt
  multimodal_safe_rl_mse_e1600:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_1600.pt
  multimodal_safe_rl_mse_e2000:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_2000.pt
  multimodal_safe_rl_mse_s1_e100:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse_s1/episodes_100.pt
  multimodal_safe_rl_mse_s1_e200:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse_s1/episodes_200.pt
  multimodal_safe_rl_mse_s1_e400:
    method: multimodal_safe_rl
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse_s1/episodes_400.pt
  multimodal_unbounded_e1600:
    method: multimodal
    checkpoint_path: results/data_efficiency_cpu/heads/multimodal_unbounded/episodes_1600.pt
study:
  name: data_efficiency
  data: /work/data/sim_b_cpu
  parts:
    force_model_t5:
    - trajectories_per_region=5
    force_model_t10:
    - trajectories_per_region=10
    force_model_t20:
    - trajectories_per_region=20
    force_model_t35:
    - trajectories_per_region=35
    force_model_t35_s1:
    - trajectories_per_region=35
    - seed=1
  curves:
    fcvp:
      x: sim_b_trajectories
      rows:
      - fcvp_t5
      - fcvp_t10
      - fcvp_t20
      - fcvp_t35
    fcvp_margin_2:
      x: sim_b_trajectories
      rows:
      - fcvp_t35_m2
    fcvp_seed_1:
      x: sim_b_trajectories
      rows:
      - fcvp_t35_s1
    fcvp_margin_2_seed_1:
      x: sim_b_trajectories
      rows:
      - fcvp_t35_m2_s1
    multimodal:
      x: sim_b_trajectories
      rows:
      - multimodal
    force_residual:
      x: sim_b_trajectories
      rows:
      - force_residual
    multimodal_safe_rl:
      x: sim_b_trajectories
      rows:
      - multimodal_safe_rl
    multimodal_long:
      x: sim_b_trajectories
      rows:
      - multimodal_e100
      - multimodal_e200
      - multimodal_e400
      - multimodal_e800
    force_residual_long:
      x: sim_b_trajectories
      rows:
      - force_residual_e100
      - force_residual_e200
      - force_residual_e400
      - force_residual_e800
    force_residual_mse_long:
      x: sim_b_trajectories
      rows:
      - force_residual_mse_e100
      - force_residual_mse_e200
      - force_residual_mse_e400
      - force_residual_mse_e800
      - force_residual_mse_e1600
      - force_residual_mse_e2000
    force_residual_mse_reach1:
      x: sim_b_trajectories
      rows:
      - force_residual_mse_reach1_e100
      - force_residual_mse_reach1_e200
      - force_residual_mse_reach1_e400
      - force_residual_mse_reach1_e800
      - force_residual_mse_reach1_e1600
      - force_residual_mse_reach1_e2000
    force_residual_mse_reach1_bc8:
      x: sim_b_trajectories
      rows:
      - force_residual_mse_reach1_bc8_e100
      - force_residual_mse_reach1_bc8_e200
      - force_residual_mse_reach1_bc8_e400
      - force_residual_mse_reach1_bc8_e800
    force_residual_mse_bc05:
      x: sim_b_trajectories
      rows:
      - force_residual_mse_bc05_e100
      - force_residual_mse_bc05_e200
      - force_residual_mse_bc05_e400
      - force_residual_mse_bc05_e800
    multimodal_safe_rl_long:
      x: sim_b_trajectories
      rows:
      - multimodal_safe_rl_e100
      - multimodal_safe_rl_e200
      - multimodal_safe_rl_e400
    multimodal_mse_long:
      x: sim_b_trajectories
      rows:
      - multimodal_mse_e100
      - multimodal_mse_e200
      - multimodal_mse_e400
      - multimodal_mse_e800
      - multimodal_mse_e1600
      - multimodal_mse_e2000
    multimodal_safe_rl_mse_long:
      x: sim_b_trajectories
      rows:
      - multimodal_safe_rl_mse_e100
      - multimodal_safe_rl_mse_e200
      - multimodal_safe_rl_mse_e400
      - multimodal_safe_rl_mse_e800
      - multimodal_safe_rl_mse_e1600
      - multimodal_safe_rl_mse_e2000
    multimodal_safe_rl_mse_seed_1:
      x: sim_b_trajectories
      rows:
      - multimodal_safe_rl_mse_s1_e100
      - multimodal_safe_rl_mse_s1_e200
      - multimodal_safe_rl_mse_s1_e400
    multimodal_unbounded:
      x: sim_b_trajectories
      rows:
      - multimodal_unbounded_e1600
  overlay: true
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
