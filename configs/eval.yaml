# fcvp-rl eval: run a policy once on every episode of a fixed schedule (per seed) and
# write episodes.csv, forces.csv, metrics.json and table.md to hydra's run folder, both
# evaluation protocols (paper: no safety stop, violation over the horizon; robot: the
# stop ends the episode) with 95% bootstrap intervals. Every key is declared here, so
# a misspelt one is an error.
# Env options, as in every command: env.<key>=... for a key of the env yaml (env.tau=2.0),
# +env.<key>=... for any other DressingEnv keyword (+env.substeps=20).
defaults:
  - env: sim_b           # physics set, configs/env/<name>.yaml (sim_a | sim_b): its physics and env options
  - method: null         # a registered method instead of `policy` (configs/method/<name>.yaml):
  - _self_               #   method=fcvp method.policy_path=...
policy: scripted         # scripted (privileged teacher) | random | a checkpoint path; unused with method=
compare: []              # more policies on the same episodes, beside it in the table: [scripted,random]
split: heldout           # heldout (bodies 36-44 of every region) | train (bodies 0-35, 45-53)
size: cpu                # smoke (4 episodes) | cpu (bodies 36, 40, 44: 60) | paper (all: 180); train: 4 | 60 | 900
regions: [0, 1, 2, 3]    # arm-pose regions of the schedule (forward, bent, abducted, lowered)
garments: [gown, cardigan_1, cardigan_2, cardigan_3, cardigan_4]
num_envs: 16             # episodes stepped together
seed: 0                  # env seed (point cloud noise) and policy seed (random actions, sampling)
seeds: null              # several seeds on the same schedule, e.g. [0,1,2]; null: [seed]
deterministic: true      # act in the policy's mode (ExplorationType.DETERMINISTIC)
progress: true           # progress bar per policy
plugins: []             # python files or modules that register more methods (README: Add a baseline)
