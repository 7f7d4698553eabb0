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
methods: [multimodal, force_residual, multimodal_safe_rl]
variants:
  fcvp_t5: {method: fcvp, parts: {force_model: force_model_t5}}
  fcvp_t10: {method: fcvp, parts: {force_model: force_model_t10}}
  fcvp_t20: {method: fcvp, parts: {force_model: force_model_t20}}
  fcvp_t35: {method: fcvp, parts: {force_model: force_model_t35}}
paper: false
study:
  name: data_efficiency
  data: null               # the force models' sim-B dataset; null: collected (or train=true's)
  parts:                   # part -> its fcvp-rl train-force-model overrides
    force_model_t5: [trajectories_per_region=5]
    force_model_t10: [trajectories_per_region=10]
    force_model_t20: [trajectories_per_region=20]
    force_model_t35: [trajectories_per_region=35]
  curves:                  # x: each row's sim-B trajectories per region, as the figure records them
    fcvp: {x: sim_b_trajectories, rows: [fcvp_t5, fcvp_t10, fcvp_t20, fcvp_t35]}
    multimodal: {x: sim_b_trajectories, rows: [multimodal]}
    force_residual: {x: sim_b_trajectories, rows: [force_residual]}
    multimodal_safe_rl: {x: sim_b_trajectories, rows: [multimodal_safe_rl]}
  overlay: true            # one panel per metric, every method on it
  metrics: [paper.force_violation, paper.dressed_ratio, robot.force_violation, robot.dressed_ratio]
