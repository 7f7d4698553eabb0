# fcvp-rl train: train a method in a simulator at a scale.
#   fcvp-rl train method=vision_only env=sim_a scale=cpu
# Outputs (checkpoints, logs, train.json) go to hydra's run folder; to resume a run,
# point hydra at it: fcvp-rl train ... resume=true hydra.run.dir=<that folder>
defaults:
  - env: sim_a            # the physics set to train in (configs/env/)
  - method: vision_only   # what to train (configs/method/)
  - scale: cpu            # budgets (configs/scale/): smoke (CI, minutes), cpu (2 cores, < 90 min), paper
  - _self_
seed: 0
resume: false             # continue from the run folder's last checkpoints
num_envs: 16              # batched env slots for collection (one process)
progress: true            # tqdm bars
publish: null             # a folder to copy policy.pt, train.json and the CSV logs to (e.g. results/vision_only_cpu)
