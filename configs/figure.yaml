# fcvp-rl figure: the sim2sim comparison (the paper's Fig. 4): every method evaluated in
# sim B on the held-out bodies of every region, under both evaluation protocols (paper:
# no safety stop, violation over the horizon; robot: the stop ends the episode), with 95%
# bootstrap intervals; writes table.md, card.md, tradeoff.png, force_density.png,
# force_box.png, episodes.csv, forces.csv, metrics.json and config.yaml to hydra's run
# folder.
#   fcvp-rl figure                              # cpu: the committed checkpoints, evaluation only
#   fcvp-rl figure scale=smoke                  # CI-sized: trains every part tiny, then evaluates
#   fcvp-rl figure scale=cpu train=true         # retrains every part at cpu budgets (hours)
defaults:
  - env: sim_b            # where every method is tested (configs/env/): its physics and env options
  - scale: cpu            # budgets for train=true, and the schedule's size: smoke | cpu | paper
  - _self_
methods: [fcvp, vision_only, vision_random, force_only, multimodal, force_residual, multimodal_safe_rl]
train: ${scale.figure.train}   # true: train every part first (into <run>/train/); false: use `checkpoints`
checkpoints:              # train=false: the trained parts (paths relative to the working folder or the repository);
                          # a list: one file per training seed, the k-th acting at the k-th of `seeds` (docs/evaluation.md)
  vision_only: results/vision_only_cpu/policy.pt                # pi_v: policy_path of every method that uses it
  force_model: results/fcvp_cpu/force_model/force_model.pt       # force_model_path of every method that uses it (fcvp, force_only)
  multimodal: results/multimodal_cpu/policy.pt                   # checkpoint_path of that method
  force_residual: results/force_residual_cpu/policy.pt
  multimodal_safe_rl: results/heads_cpu/multimodal_safe_rl/s0/policy.pt   # trained to convergence (seed 0; s1, s2 beside it)
plugins: []               # python files or modules that register more methods (README: Add a baseline)
method_options: {}        # per-method options over their yaml: +method_options.fcvp.num_candidates=256
variants: {}              # more rows: a method run again with other options, row -> {method: <name>, options}:
                          #   +variants.fcvp_oracle_h3={method:fcvp_oracle,lookahead:3}
study: null               # a study's plot (fcvp-rl figure +study=<name>, configs/study/): curves of rows against an option
stage_overrides: []       # train=true: overrides for every training stage, e.g. ["env.horizon=20"] (the force model's stage takes those that are not env options)
resume: false             # train=true: skip finished stages, continue an interrupted one (same hydra.run.dir)
stage_launcher:           # where train=true's (and a study's) stages run
  cluster: null           # null: a subprocess here | local | slurm: a job of submitit's executor each, waited for
  parameters: {}          # submitit's executor parameters: timeout_min, slurm_partition, gpus_per_node, cpus_per_task, ...
split: heldout            # heldout (reported) | train (bodies 0-35, 45-53, for tuning)
size: null                # the schedule's size; null: the scale's (smoke: 4 episodes, cpu: 60, paper: 180)
num_envs: 16              # episodes stepped together
seed: 0                   # env, policy and training seed
seeds: null               # evaluation seeds, the same schedule each, e.g. [0,1,2]; null: [seed]
paper: true               # draw the paper's numbers beside ours (hollow markers, own axis)
progress: true
