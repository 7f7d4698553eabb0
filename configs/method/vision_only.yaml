# The vision policy pi_v: a segmentation PointNet++ actor read at the gripper point
# (TanhNormal over the 6D action), trained in sim A. On a CPU: DAgger from the scripted
# privileged teacher, then (budget permitting) SAC fine-tuning with a BC term.
name: vision_only
policy:                   # fcvp_rl.policies.PolicyConfig
  preset: cpu             # PointNet++ widths: cpu (narrow) or paper (the prior work's)
  min_scale: 0.01         # floor of the action scale
  init_scale: 0.3         # the scale an untrained actor starts near
  critic: latent          # SAC critic: latent (action on the cloud latent), pointwise, privileged (sim A only)
  critic_latent: 256
  critic_hidden: [256, 256]
# Acting (fcvp-rl eval method=vision_only): the trained actor, executed in its mode.
policy_path: null         # a policy checkpoint: policy.pt of fcvp-rl train (e.g. results/vision_only_cpu/policy.pt)
