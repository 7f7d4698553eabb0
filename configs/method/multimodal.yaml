# Multimodal Policy: SAC on the vision feature and the wrist force history, from the
# shipped vision policy's weights, pretrained in sim A and fine-tuned in sim B with a
# force penalty in the reward (fcvp_rl.finetune; budgets in configs/scale/<scale>.yaml).
#   fcvp-rl train method=multimodal env=sim_b method.policy_path=results/vision_only_cpu/policy.pt
#   fcvp-rl eval method=multimodal method.policy_path=... method.checkpoint_path=<run>/policy.pt
name: multimodal
policy_path: null         # the vision policy pi_v (policy.pt of fcvp-rl train method=vision_only)
checkpoint_path: null     # acting: the trained head (policy.pt of fcvp-rl train method=multimodal)
head:                     # training: fcvp_rl.heads.HeadConfig (kind, widths and history come from pi_v and the env)
  hidden: [256, 256]
  force_scale: 5.0        # N: forces are divided by this before the MLP (about tau)
force_weight: 0.1         # training: reward penalty per newton above tau (the env's default is 0.05)
