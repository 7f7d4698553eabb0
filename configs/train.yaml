# fcvp-rl train: train a method in a simulator at a scale, with the method's own trainer
# and its budget at that scale (`budgets.<scale>` of configs/method/<name>.yaml).
#   fcvp-rl train method=vision_only env=sim_a scale=cpu
#   fcvp-rl train method=multimodal env=sim_b method.policy_path=results/vision_only_cpu/policy.pt
# (The force model is a part, not a method: fcvp-rl train-force-model, configs/force_model.yaml.)
# Outputs (checkpoints, logs, train.json) go to hydra's run folder; to resume a run,
# point hydra at it: fcvp-rl train ... resume=true hydra.run.dir=<that folder>
# Episode rule: training and validation episodes end at the safety stop (the env's
# stop_at_limit=true, as on a robot); the reported evaluation (fcvp-rl eval / figure)
# runs every episode to the horizon and reads both protocols off it.
defaults:
  - env: sim_a            # the physics set to train in (configs/env/)
  - method: vision_only   # what to train (configs/method/): a method with its own trainer (fcvp-rl methods)
  - scale: cpu            # which budgets: smoke (CI, minutes), cpu (2 cores, < 90 min), paper
  - _self_
seed: 0
resume: false             # continue from the run folder's last checkpoints
num_envs: 16              # batched env slots for collection (one process)
progress: true            # tqdm bars
plugins: []               # python files or modules that register more methods (README: Add a baseline)
publish: null             # a folder to copy policy.pt, train.json and the CSV logs to (e.g. results/vision_only_cpu)
