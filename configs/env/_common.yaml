# What the physics sets share: sim_a.yaml and sim_b.yaml take it first in their defaults
# list, then add their own `physics` block. `id` names the registered env
# (envs/registry.py); every other key is a DressingEnv option: a field of ScenarioConfig,
# TaskConfig, SensorConfig or ClothConfig (envs/config.py), by name.
id: Dressing-v0
physics: ???             # each set's own (sim_a.yaml, sim_b.yaml); declared here to keep its place
num_envs: 1
garments: [gown, cardigan_1, cardigan_2, cardigan_3, cardigan_4]
regions: [0, 1, 2, 3]
horizon: 150            # every episode runs this long; in training the safety stop ends one sooner
force_key: arm_force
# tau, N: the force constraint. Rule (after the paper, which took it from successful,
# safe trials): the 90th percentile of per-step `force` in sim-B trajectories that never
# passed the safety limit, on training bodies:
#   fcvp-rl collect policy=results/vision_only_cpu/policy.pt size=cpu out=data/sim_b_cpu
#   fcvp-rl calibrate-tau data=data/sim_b_cpu hydra.run.dir=results/tau_calibration_cpu
# results/tau_calibration_cpu/tau.json: 67 of 180 trajectories, 10050 steps; p50 1.88,
# p75 3.46, p90 5.74, p95 7.38 N. An earlier collection by the same command (at
# commits 08d884b-d76439a; the cloth is chaotic) read p90 5.48 N; 5.5 N is kept, inside
# that spread (the paper: 5.4 N on people). One override: env.tau=... (DressingEnv's default is 1 N).
tau: 5.5
safety_limit: 15.0       # N, the hard safety stop (the paper's human study stopped at 15 N)
history: 5               # force_history: the last N ee_force readings
