# The force dynamics model d(o_t, F_t, a_t) -> f_{t+1} (paper IV-A), learned from sim-B data
# (`data=<folder>` of train.yaml, written by fcvp-rl collect). Inputs: the gripper-centred
# point cloud, the wrist force history and the action (the policy view only); target: the
# constrained force `force` at t+1 (arm_force by default, which a robot does not sense).
name: force_model
model:                    # fcvp_rl.force_model.ForceModelConfig
  preset: cpu             # PointNet++ encoder widths: cpu (narrow) or paper (the prior work's)
  latent: 128             # cloud latent width
  history: 5              # N, the force history length: must match the data's (the env's history)
  past_actions: 0         # M in {0, 1, 3, 5}: the last M executed actions as extra input (the paper: 0 is best)
  ensemble: 1             # E MLP heads over the shared encoder; predict's std is their spread
  hidden: [256, 256]      # widths of each head
  target: absolute        # absolute (f_{t+1}) | delta (f_{t+1} - f_t; needs force_key ee_force)
  force_key: arm_force    # the constrained force the data's `force` is: must match the data
val_bodies: [30, 31, 32, 33, 34, 35]   # training bodies whose rows validate (early stopping); 36-44 stay held out
