# @package _global_
# A new domain learned from a few trajectories: sim C (configs/env/sim_c.yaml, a new person
# and garment), on its held-out schedule. Zero-shot rows: every method as trained in sim B.
# Adapted rows: FCVP's force model fine-tuned (init_from the sim-B model) on the first n
# sim-C trajectories per region that fcvp-rl collect takes as the paper does (pi_v, p =
# 0.1), n in {5, 10, 20}, plus the 5 of its validation body (30) per region; each head
# fine-tuned by its own RL in sim C from its sim-B weights, the snapshots after 20, 40 and
# 80 sim-C episodes begun (5, 10 and 20 per region), no validation episodes (each would be
# another interaction with the person). `study.budgets` holds these counts per scale
# (scale=smoke: a tiny run of every stage); ${part:<name>} is checkpoints.<name> as a
# path that works from any folder. Each row's x is the sim-C trajectories its parts
# consumed, read from their checkpoints (the table's trajectory and frame columns, and the
# training-time cost of each adaptation, are the new domain's).
#   fcvp-rl figure +study=adaptation env=sim_c 'seeds=[0,1,2]' hydra.run.dir=results/adaptation_cpu
# Run it from the repository root (the parts' paths are checkpoints' relative paths).
methods: [fcvp, vision_only, multimodal, multimodal_safe_rl]
variants:
  fcvp_n5: {method: fcvp, parts: {force_model: force_model_c_n5}}
  fcvp_n10: {method: fcvp, parts: {force_model: force_model_c_n10}}
  fcvp_n20: {method: fcvp, parts: {force_model: force_model_c_n20}}
  multimodal_n5: {method: multimodal, parts: {checkpoint_path: "multimodal_c@episodes_${study.budget.episodes.0}"}}
  multimodal_n10: {method: multimodal, parts: {checkpoint_path: "multimodal_c@episodes_${study.budget.episodes.1}"}}
  multimodal_n20: {method: multimodal, parts: {checkpoint_path: "multimodal_c@episodes_${study.budget.episodes.2}"}}
  multimodal_safe_rl_n5: {method: multimodal_safe_rl, parts: {checkpoint_path: "multimodal_safe_rl_c@episodes_${study.budget.episodes.0}"}}
  multimodal_safe_rl_n10: {method: multimodal_safe_rl, parts: {checkpoint_path: "multimodal_safe_rl_c@episodes_${study.budget.episodes.1}"}}
  multimodal_safe_rl_n20: {method: multimodal_safe_rl, parts: {checkpoint_path: "multimodal_safe_rl_c@episodes_${study.budget.episodes.2}"}}
paper: false
study:
  name: adaptation
  budget: ${.budgets.${scale.name}}
  budgets:                 # per scale: the force models' n (sim-C trajectories per region), each
    smoke:                 # head's sim-C RL frames and its snapshots (sim-C episodes begun)
      trajectories: [1, 1, 1]
      frames: 40
      episodes: [2, 4, 8]
    cpu: &adapt_cpu
      trajectories: [5, 10, 20]
      frames: 16000
      episodes: [20, 40, 80]   # 5, 10 and 20 per region
    paper: *adapt_cpu
  collect: [env=sim_c]     # the new domain's data, on its training bodies, as the paper collects
  parts:                   # force models: fcvp-rl train-force-model overrides; heads: fcvp-rl train's
    force_model_c_n5: ['trajectories_per_region=${study.budget.trajectories.0}', 'val_bodies=[30]', 'init_from=${part:force_model}']
    force_model_c_n10: ['trajectories_per_region=${study.budget.trajectories.1}', 'val_bodies=[30]', 'init_from=${part:force_model}']
    force_model_c_n20: ['trajectories_per_region=${study.budget.trajectories.2}', 'val_bodies=[30]', 'init_from=${part:force_model}']
    multimodal_c:
      train: [method=multimodal, env=sim_c, 'method.policy_path=${part:vision_only}',
              'method.checkpoint_path=${part:multimodal}',
              'method.budgets.${scale.name}.finetune.sac.total_frames=${study.budget.frames}',
              'method.budgets.${scale.name}.finetune.sac.eval_every=0',
              '+method.budgets.${scale.name}.finetune.sac.snapshot_episodes=${study.budget.episodes}']
      snapshots: &snapshots ['episodes_${study.budget.episodes.0}', 'episodes_${study.budget.episodes.1}', 'episodes_${study.budget.episodes.2}']
    multimodal_safe_rl_c:
      train: [method=multimodal_safe_rl, env=sim_c, 'method.policy_path=${part:vision_only}',
              'method.checkpoint_path=${part:multimodal_safe_rl}',
              'method.budgets.${scale.name}.finetune.sac.total_frames=${study.budget.frames}',
              'method.budgets.${scale.name}.finetune.sac.eval_every=0',
              '+method.budgets.${scale.name}.finetune.sac.snapshot_episodes=${study.budget.episodes}']
      snapshots: *snapshots
  curves:                  # x: each row's sim-C trajectories, read from its checkpoints
    FCVP (force model fine-tuned): {x: sim_b_trajectories, rows: [fcvp_n5, fcvp_n10, fcvp_n20]}
    Multimodal (RL in sim C): {x: sim_b_trajectories, rows: [multimodal_n5, multimodal_n10, multimodal_n20]}
    SAC-Lagrangian (RL in sim C): {x: sim_b_trajectories, rows: [multimodal_safe_rl_n5, multimodal_safe_rl_n10, multimodal_safe_rl_n20]}
  metrics: [paper.force_violation, paper.dressed_ratio, robot.force_violation, robot.stop]
