# Sim A: the simulator the vision policy trains in (the paper's "simulation").
# `physics` multiplies or replaces the garment's own parameters (envs/garments.py);
# everything else is a DressingEnv option: a field of ScenarioConfig, TaskConfig,
# SensorConfig or ClothConfig (envs/config.py), by name.
id: Dressing-v0
physics:
  name: sim_a
  stiffness_scale: 1.0     # x the garment's stretch and bend moduli
  density_scale: 1.0       # x the garment's areal density (mass)
  damping: 0.5             # 1/s
  friction_static: 0.5
  friction_dynamic: 0.4
  grip_stiffness: 200.0    # N/m, the robot's impedance
  grip_damping: 12.0       # N s/m
num_envs: 1
garments: [gown, cardigan_1, cardigan_2, cardigan_3, cardigan_4]
regions: [0, 1, 2, 3]
horizon: 150            # every episode runs this long; in training the safety stop ends one sooner
force_key: arm_force
# tau, N: the force constraint. Rule (after the paper, which took it from successful,
# safe trials): the 90th percentile of per-step `force` in sim-B episodes that did not
# hit the safety stop, on training bodies. Measured on `fcvp-rl collect size=cpu` (the
# vision policy sampling, p = 0.1 uniform; 180 trajectories, 66 without a stop, 9900
# steps): median 1.85, p75 3.22, p90 5.48, p95 7.32 N. (The paper: 5.4 N on people.)
# One override: env.tau=... (the DressingEnv default is 1 N, the shipped vision
# policy's card used 1 N).
tau: 5.5
safety_limit: 15.0       # N, the hard safety stop (the paper's human study stopped at 15 N)
history: 5               # force_history: the last N ee_force readings
