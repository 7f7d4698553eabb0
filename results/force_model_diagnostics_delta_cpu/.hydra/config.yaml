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
force_model: results/force_model_delta_cpu/force_model.pt
policy: results/vision_only_cpu/policy.pt
split: heldout
size: cpu
regions:
- 0
- 1
- 2
- 3
garments:
- gown
- cardigan_1
- cardigan_2
- cardigan_3
- cardigan_4
num_envs: 4
every: 10
num_candidates: 64
uniform_prob: 0.1
tau: null
seed: 0
