env:
  id: Dressing-v0
  physics:
    name: sim_a
    stiffness_scale: 1.0
    density_scale: 1.0
    damping: 0.5
    friction_static: 0.5
    friction_dynamic: 0.4
    grip_stiffness: 200.0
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
  motion:
    family: drift
    drift_duration: 2.0
source: env
episode:
  garment: gown
  region: 1
  body: 0
  policy: scripted
  steps: 20
  seed: 0
scene:
  bend_deg: -30.0
  path: follow
  speed: 0.02
  steps: 25
  settle_steps: 5
  n_around: 20
  n_along: 20
solver:
  substeps: 20
  iterations: 2
  compile: false
cloth: {}
threshold: 15.0
fps: 10
output: render_drift.gif
