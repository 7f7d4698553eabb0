# Force Residual Policy: a residual SAC head on the vision feature, the wrist force history
# and pi_v's action, trained in sim B on top of the frozen vision policy; the env executes
# clip(pi_v's mode + residual_scale * delta, -1, 1) (fcvp_rl.finetune; budgets in configs/scale/).
#   fcvp-rl train method=force_residual env=sim_b method.policy_path=results/vision_only_cpu/policy.pt
name: force_residual
policy_path: null         # the vision policy pi_v (policy.pt of fcvp-rl train method=vision_only)
checkpoint_path: null     # acting: the trained residual head (policy.pt of fcvp-rl train method=force_residual)
residual_scale: 0.5       # the residual's reach per action component
head:                     # training: fcvp_rl.heads.HeadConfig
  hidden: [256, 256]
  force_scale: 5.0        # N
  init_scale: 0.1         # the residual's initial spread (before the tanh)
