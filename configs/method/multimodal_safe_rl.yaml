# Multimodal Safe RL: SAC-Lagrangian (fcvp_rl.algos.sac_lagrangian) on the vision feature and
# the wrist force history, cost = the env's force violation max(0, f - tau); pretrained in
# sim A, fine-tuned in sim B (fcvp_rl.finetune; budgets, cost limit and multiplier in configs/scale/).
#   fcvp-rl train method=multimodal_safe_rl env=sim_b method.policy_path=results/vision_only_cpu/policy.pt
name: multimodal_safe_rl
policy_path: null         # the vision policy pi_v (policy.pt of fcvp-rl train method=vision_only)
checkpoint_path: null     # acting: the trained head (policy.pt of fcvp-rl train method=multimodal_safe_rl)
head:                     # training: fcvp_rl.heads.HeadConfig
  hidden: [256, 256]
  force_scale: 5.0        # N
