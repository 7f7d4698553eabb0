# @package _global_
# FCVP's feasibility margin tuned on training bodies, against the caution SAC-Lagrangian
# learns: FCVP with the data_efficiency study's 35-trajectory force model (45 sim-B
# trajectories per region, validation's included) at margins 0-3 N, and the mse-anchored
# SAC-Lagrangian head at 200 sim-B episodes (50 per region), all on the training bodies'
# schedule (split=train: bodies 0, 18 and 35 of every region). The rule, fixed before the
# run: the smallest margin whose paper-protocol violation is at most the head's; that
# margin's FCVP is then a held-out row of the data_efficiency study (`fcvp_t35_m2`).
#   fcvp-rl figure +study=margin_tuning 'seeds=[0]' hydra.run.dir=results/margin_tuning_cpu
# Trains nothing: the committed force model (every FCVP row's, through `checkpoints`) and
# the snapshot named below.
methods: []
checkpoints:
  force_model: results/data_efficiency_cpu/train/force_model_t35/force_model.pt
split: train
variants:
  fcvp_t35_m0: {method: fcvp}
  fcvp_t35_m05: {method: fcvp, margin: 0.5}
  fcvp_t35_m1: {method: fcvp, margin: 1.0}
  fcvp_t35_m15: {method: fcvp, margin: 1.5}
  fcvp_t35_m2: {method: fcvp, margin: 2.0}
  fcvp_t35_m3: {method: fcvp, margin: 3.0}
  multimodal_safe_rl_mse_e200: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_200.pt}
paper: false
study:
  name: margin_tuning
  curves:                  # option -> its values and the rows that run them
    margin (N): {x: [0.0, 0.5, 1.0, 1.5, 2.0, 3.0], rows: [fcvp_t35_m0, fcvp_t35_m05, fcvp_t35_m1, fcvp_t35_m15, fcvp_t35_m2, fcvp_t35_m3]}
    SAC-Lagrangian (sim-B episodes): {x: [200], rows: [multimodal_safe_rl_mse_e200]}
  metrics: [paper.force_violation, paper.dressed_ratio, paper.success, robot.success]   # infeasible steps: the card
