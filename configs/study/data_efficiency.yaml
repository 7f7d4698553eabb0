# @package _global_
# The paper's data-efficiency claim as a curve (its Sec. VI-A gives it as a table): FCVP
# with the force model trained on the first 5, 10, 20 and 35 training trajectories of each
# region of one sim-B dataset (nested subsets; the validation bodies' rows stay all; 35 is
# all of `collect size=cpu`), and the three sim-B RL heads at their committed budgets,
# every method on one axis: its sim-B trajectories per region (the figure's count: for
# FCVP the dataset's trajectories its model saw, validation's included; for a head the
# episodes of its sim-B training env), on the figure's protocol.
#   fcvp-rl figure +study=data_efficiency study.data=<a sim-B dataset> hydra.run.dir=results/data_efficiency_cpu
# Trains the four force models (the scale's budget; each epoch as many updates as a pass
# over all the training rows, so the models differ in data, not in updates) into
# <run>/train/. More points of a head's curve: a head trained with
# +method.budgets.<scale>.finetune.sac.snapshot_episodes=[...] saves its actor at those
# episode counts (<run>/finetune/snapshots/episodes_<n>.pt), each a variant's
# checkpoint_path, added to the head's curve.
# The `*_long` curves are such snapshots (committed in results/data_efficiency_cpu/heads/)
# of one long sim-B run per head: 300k frames asked, the BC anchor kept, no early
# stopping (patience 0), the temperature bounded (max_alpha 0.1; unbounded it overtook
# the anchor, the `multimodal_unbounded` row), SAC-Lagrangian with the PID multiplier;
# each resumable (resume=true), e.g.
#   fcvp-rl train method=multimodal env=sim_b method.policy_path=results/vision_only_cpu/policy.pt
#     method.budgets.cpu.finetune.sac.total_frames=300000 method.budgets.cpu.finetune.sac.patience=0
#     method.budgets.cpu.finetune.sac.eval_every=20000 method.budgets.cpu.finetune.sac.checkpoint_every=10000
#     '+method.budgets.cpu.finetune.sac.snapshot_episodes=[100,200,400,800,1600,2400]'
#     +method.budgets.cpu.finetune.sac.max_alpha=0.1 resume=true hydra.run.dir=<run>
# and for multimodal_safe_rl, in both stages (P=method.budgets.cpu.pretrain, then .finetune):
#     +$P.sac.multiplier=pid +$P.sac.pid_kp=0.1 +$P.sac.pid_ki=5.0e-5 +$P.sac.pid_kd=0.01
#     +$P.sac.max_alpha=0.1
# (OmniSafe's CPPOPID gains; its ki of 0.01 per epoch divided by the 200 updates per
# batch, as this multiplier steps with every update).
# The `multimodal_mse_long` curve is a run of multimodal with the anchor's mse term
# (bc_loss=mse: TD3+BC's squared distance of the actor's mean to pi_v's action, which leaves
# the actor's scale to the temperature), in both stages (P=...pretrain, F=...finetune):
#     $P.bc_loss=mse +$P.max_alpha=0.1 $F.bc_loss=mse, then the finetune overrides above
# and the `multimodal_safe_rl_mse_long` curve the same for multimodal_safe_rl, with the PID
# multiplier's overrides above in both stages; `multimodal_safe_rl_mse_seed_1` is that run
# again with seed=1 to $F.total_frames=54400 (400 sim-B episodes); `force_residual_mse_long`
# a run of force_residual with $F.bc_loss=mse and the finetune overrides above;
# `force_residual_mse_reach1` that run at method.residual_scale=1.0 (the residual's reach;
# its anchor on delta then weighs the executed action's distance to pi_v's as the
# multimodal head's does: results/data_efficiency_cpu/reach/ says why), and
# `force_residual_mse_reach1_bc8` at reach 1.0 with $F.bc_weight=8.0 (its anchor then weighs
# as at reach 0.5: against force_residual_mse_long only the reach differs) to
# $F.total_frames=100000; `force_residual_mse_bc05` at reach 0.5 with $F.bc_weight=0.5 (its
# anchor then weighing as the multimodal head's: against force_residual_mse_reach1 only the
# reach differs) to $F.total_frames=100000.
# A second training seed at FCVP's largest subset: the part force_model_t35_s1 (seed=1),
# FCVP with it at margin 0 and at the margin tuned on training bodies (2 N,
# results/margin_tuning_cpu).
methods: [multimodal, force_residual, multimodal_safe_rl]
variants:
  fcvp_t5: {method: fcvp, parts: {force_model: force_model_t5}}
  fcvp_t10: {method: fcvp, parts: {force_model: force_model_t10}}
  fcvp_t20: {method: fcvp, parts: {force_model: force_model_t20}}
  fcvp_t35: {method: fcvp, parts: {force_model: force_model_t35}}
  fcvp_t35_m2: {method: fcvp, margin: 2.0, parts: {force_model: force_model_t35}}   # margin tuned on training bodies: results/margin_tuning_cpu
  fcvp_t35_s1: {method: fcvp, parts: {force_model: force_model_t35_s1}}
  fcvp_t35_m2_s1: {method: fcvp, margin: 2.0, parts: {force_model: force_model_t35_s1}}
  multimodal_e100: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal/episodes_100.pt}
  multimodal_e200: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal/episodes_200.pt}
  multimodal_e400: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal/episodes_400.pt}
  multimodal_e800: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal/episodes_800.pt}
  force_residual_e100: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual/episodes_100.pt}
  force_residual_e200: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual/episodes_200.pt}
  force_residual_e400: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual/episodes_400.pt}
  force_residual_e800: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual/episodes_800.pt}
  force_residual_mse_e100: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_100.pt}
  force_residual_mse_e200: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_200.pt}
  force_residual_mse_e400: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_400.pt}
  force_residual_mse_e800: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_800.pt}
  force_residual_mse_e1600: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_1600.pt}
  force_residual_mse_e2000: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse/episodes_2000.pt}
  force_residual_mse_reach1_e100: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_100.pt}
  force_residual_mse_reach1_e200: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_200.pt}
  force_residual_mse_reach1_e400: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_400.pt}
  force_residual_mse_reach1_e800: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_800.pt}
  force_residual_mse_reach1_e1600: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_1600.pt}
  force_residual_mse_reach1_e2000: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1/episodes_2000.pt}
  force_residual_mse_reach1_bc8_e100: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1_bc8/episodes_100.pt}
  force_residual_mse_reach1_bc8_e200: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1_bc8/episodes_200.pt}
  force_residual_mse_reach1_bc8_e400: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1_bc8/episodes_400.pt}
  force_residual_mse_reach1_bc8_e800: {method: force_residual, residual_scale: 1.0, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_reach1_bc8/episodes_800.pt}
  force_residual_mse_bc05_e100: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_bc05/episodes_100.pt}
  force_residual_mse_bc05_e200: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_bc05/episodes_200.pt}
  force_residual_mse_bc05_e400: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_bc05/episodes_400.pt}
  force_residual_mse_bc05_e800: {method: force_residual, checkpoint_path: results/data_efficiency_cpu/heads/force_residual_mse_bc05/episodes_800.pt}
  multimodal_safe_rl_e100: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl/episodes_100.pt}
  multimodal_safe_rl_e200: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl/episodes_200.pt}
  multimodal_safe_rl_e400: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl/episodes_400.pt}
  multimodal_mse_e100: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_100.pt}
  multimodal_mse_e200: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_200.pt}
  multimodal_mse_e400: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_400.pt}
  multimodal_mse_e800: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_800.pt}
  multimodal_mse_e1600: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_1600.pt}
  multimodal_mse_e2000: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_mse/episodes_2000.pt}
  multimodal_safe_rl_mse_e100: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_100.pt}
  multimodal_safe_rl_mse_e200: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_200.pt}
  multimodal_safe_rl_mse_e400: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_400.pt}
  multimodal_safe_rl_mse_e800: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_800.pt}
  multimodal_safe_rl_mse_e1600: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_1600.pt}
  multimodal_safe_rl_mse_e2000: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse/episodes_2000.pt}
  multimodal_safe_rl_mse_s1_e100: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse_s1/episodes_100.pt}
  multimodal_safe_rl_mse_s1_e200: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse_s1/episodes_200.pt}
  multimodal_safe_rl_mse_s1_e400: {method: multimodal_safe_rl, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_safe_rl_mse_s1/episodes_400.pt}
  multimodal_unbounded_e1600: {method: multimodal, checkpoint_path: results/data_efficiency_cpu/heads/multimodal_unbounded/episodes_1600.pt}
paper: false
study:
  name: data_efficiency
  data: null               # the force models' sim-B dataset; null: collected (or train=true's)
  parts:                   # part -> its fcvp-rl train-force-model overrides
    force_model_t5: [trajectories_per_region=5]
    force_model_t10: [trajectories_per_region=10]
    force_model_t20: [trajectories_per_region=20]
    force_model_t35: [trajectories_per_region=35]
    force_model_t35_s1: [trajectories_per_region=35, seed=1]   # a second training seed
  curves:                  # x: each row's sim-B trajectories per region, as the figure records them
    fcvp: {x: sim_b_trajectories, rows: [fcvp_t5, fcvp_t10, fcvp_t20, fcvp_t35]}
    fcvp_margin_2: {x: sim_b_trajectories, rows: [fcvp_t35_m2]}
    fcvp_seed_1: {x: sim_b_trajectories, rows: [fcvp_t35_s1]}
    fcvp_margin_2_seed_1: {x: sim_b_trajectories, rows: [fcvp_t35_m2_s1]}
    multimodal: {x: sim_b_trajectories, rows: [multimodal]}
    force_residual: {x: sim_b_trajectories, rows: [force_residual]}
    multimodal_safe_rl: {x: sim_b_trajectories, rows: [multimodal_safe_rl]}
    multimodal_long: {x: sim_b_trajectories, rows: [multimodal_e100, multimodal_e200, multimodal_e400, multimodal_e800]}
    force_residual_long: {x: sim_b_trajectories, rows: [force_residual_e100, force_residual_e200, force_residual_e400, force_residual_e800]}
    force_residual_mse_long: {x: sim_b_trajectories, rows: [force_residual_mse_e100, force_residual_mse_e200, force_residual_mse_e400, force_residual_mse_e800, force_residual_mse_e1600, force_residual_mse_e2000]}
    force_residual_mse_reach1: {x: sim_b_trajectories, rows: [force_residual_mse_reach1_e100, force_residual_mse_reach1_e200, force_residual_mse_reach1_e400, force_residual_mse_reach1_e800, force_residual_mse_reach1_e1600, force_residual_mse_reach1_e2000]}
    force_residual_mse_reach1_bc8: {x: sim_b_trajectories, rows: [force_residual_mse_reach1_bc8_e100, force_residual_mse_reach1_bc8_e200, force_residual_mse_reach1_bc8_e400, force_residual_mse_reach1_bc8_e800]}
    force_residual_mse_bc05: {x: sim_b_trajectories, rows: [force_residual_mse_bc05_e100, force_residual_mse_bc05_e200, force_residual_mse_bc05_e400, force_residual_mse_bc05_e800]}
    multimodal_safe_rl_long: {x: sim_b_trajectories, rows: [multimodal_safe_rl_e100, multimodal_safe_rl_e200, multimodal_safe_rl_e400]}
    multimodal_mse_long: {x: sim_b_trajectories, rows: [multimodal_mse_e100, multimodal_mse_e200, multimodal_mse_e400, multimodal_mse_e800, multimodal_mse_e1600, multimodal_mse_e2000]}
    multimodal_safe_rl_mse_long: {x: sim_b_trajectories, rows: [multimodal_safe_rl_mse_e100, multimodal_safe_rl_mse_e200, multimodal_safe_rl_mse_e400, multimodal_safe_rl_mse_e800, multimodal_safe_rl_mse_e1600, multimodal_safe_rl_mse_e2000]}
    multimodal_safe_rl_mse_seed_1: {x: sim_b_trajectories, rows: [multimodal_safe_rl_mse_s1_e100, multimodal_safe_rl_mse_s1_e200, multimodal_safe_rl_mse_s1_e400]}
    multimodal_unbounded: {x: sim_b_trajectories, rows: [multimodal_unbounded_e1600]}
  overlay: true            # one panel per metric, every method on it
  metrics: [paper.force_violation, paper.dressed_ratio, robot.force_violation, robot.dressed_ratio]
