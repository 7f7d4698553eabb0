# fcvp-rl train-force-model: the force dynamics model d(o_t, F_t, a_t) -> f_{t+1} (paper
# IV-A), learned from sim-B data (`data=<folder>`, written by fcvp-rl collect); a part that
# the methods fcvp and force_only use (their force_model_path), not a method. Inputs: the
# gripper-centred point cloud, the wrist force history and the action (the policy view
# only); target: the constrained force `force` at t+1 (arm_force by default, which a robot
# does not sense).
#   fcvp-rl train-force-model scale=cpu data=data/sim_b_cpu heldout_data=data/sim_b_heldout
# Outputs (force_model.pt, force_model/ with checkpoints and the CSV log, train.json) go to
# hydra's run folder; resume=true with hydra.run.dir=<that folder> continues a run.
defaults:
  - scale: cpu            # which of `budgets` (configs/scale/): smoke | cpu | paper
  - _self_
seed: 0
resume: false             # continue from the run folder's last checkpoint (none yet: start the run)
progress: true            # tqdm bars
data: null                # the training dataset: a folder written by fcvp-rl collect (sim B, training bodies)
heldout_data: null        # a dataset of held-out bodies (collect split=heldout), scored at the end only
trajectories_per_region: null  # train on the first n training trajectories of each region (learning curves); null: all
init_from: null           # a force model (force_model.pt) of the same model config to fine-tune from (a new domain's few trajectories); null: fresh
publish: null             # a folder to copy force_model.pt, train.json and the CSV log to
threads: null             # torch intra-op threads; null: torch's (the cores). 1 beside another job on 2 cores: two 2-thread jobs at once run 3-7x slower (docs/benchmarks.md)
model:                    # fcvp_rl.models.force_model.ForceModelConfig
  preset: cpu             # PointNet++ encoder widths: cpu (narrow) or paper (the prior work's)
  latent: 128             # cloud latent width
  history: 5              # N, the force history rows read (another N than the data's is rebuilt from its readings; the env's history must be >= N)
  past_actions: 0         # M in {0, 1, 3, 5}: the last M executed actions as extra input (the paper: 0 is best)
  ensemble: 1             # E MLP heads over the shared encoder; predict's std is their spread
  hidden: [256, 256]      # widths of each head
  target: absolute        # absolute (f_{t+1}) | delta (f_{t+1} - f_t; needs force_key ee_force or constrained_input)
  force_key: arm_force    # the constrained force the data's `force` is: must match the data
  lookahead: 1            # H: target max(force[t+1..t+H]) in the trajectory (1: f_{t+1}, the paper)
  constrained_input: false  # also read f_t, the constrained force now: simulator-only with arm_force
  target_clip: null        # N: train and score on min(target, clip) (a collection without the safety stop snags to hundreds of N); null: as collected
val_bodies: [30, 31, 32, 33, 34, 35]   # training bodies whose rows validate (early stopping); 36-44 stay held out
budgets:                  # fcvp_rl.algos.force_regression.ForceTrainConfig per scale
  smoke:
    epochs: 2
    batch_size: 8
    lr: 1.0e-3
    grad_clip: 1.0
    patience: 2
    updates_per_epoch: 2
    eval_batch_size: 16
    cache_geometry: true
    logger: csv
  cpu:  # data: fcvp-rl collect size=cpu (180 trajectories)
    epochs: 30              # passes over the ~21k training rows (140 trajectories x 150 steps)
    batch_size: 64
    lr: 3.0e-4
    grad_clip: 1.0
    patience: 5             # epochs without a better validation L1 (bodies 30, 35) before stopping
    updates_per_epoch: 0    # one pass
    eval_batch_size: 256
    cache_geometry: true    # encoder sampling/neighbours once per row (~6 kB a row)
    logger: csv
  paper:  # data: fcvp-rl collect size=paper +env.stop_at_limit=false (900 trajectories)
    epochs: 200
    batch_size: 256
    lr: 3.0e-4
    grad_clip: 1.0
    patience: 20
    updates_per_epoch: 0
    eval_batch_size: 512
    cache_geometry: true
    logger: csv
