# @package _global_
# The paper's data-efficiency claim as a curve (its Sec. VI-A gives it as a table): FCVP
# with the force model trained on the first 5, 10, 20 and 35 training trajectories of each
# region of one sim-B dataset (nested subsets; the validation bodies' rows stay all; 35 is
# all of `collect size=cpu`), on the figure's protocol.
#   fcvp-rl figure +study=data_efficiency study.data=<a sim-B dataset> hydra.run.dir=results/data_efficiency_cpu
# Trains the four force models (the scale's budget; each epoch as many updates as a pass
# over all the training rows, so the models differ in data, not in updates) into
# <run>/train/. The sim-B RL heads'
# curves (their sim-B episodes on the same axis) are not part of this preset: a head
# trained with +method.budgets.<scale>.finetune.sac.snapshot_episodes=[...] saves its actor at
# those episode counts (<run>/finetune/snapshots/episodes_<n>.pt), each a variant's
# checkpoint_path.
methods: [vision_only]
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
  curves:
    sim-B training trajectories per region: {x: [5, 10, 20, 35], rows: [fcvp_t5, fcvp_t10, fcvp_t20, fcvp_t35]}
  metrics: [paper.force_violation, paper.dressed_ratio, robot.force_violation, robot.dressed_ratio]
