# fcvp-rl collect: transitions for the force dynamics model (docs/architecture.md, paper IV-A).
# A policy acts in a physics set, each action replaced by a uniform one with probability p;
# one trajectory per (region, body, garment) of the schedule. Writes a dataset folder
# (meta.json + transitions/, a TensorDict memmap; schema in fcvp_rl.data.dataset).
#   fcvp-rl collect policy=results/vision_only_cpu/policy.pt size=cpu out=data/sim_b_cpu
#   fcvp-rl collect ... split=heldout out=data/sim_b_cpu_heldout   # report-only new people
# An interrupted run resumes with the same command plus resume=true.
# Env options, as in every command: env.<key>=... for a key of the env yaml (env.horizon=50),
# +env.<key>=... for any other DressingEnv keyword (+env.substeps=20).
defaults:
  - env: sim_b            # physics set (configs/env/): its physics block and its other keys as env options
  - _self_
policy: scripted          # a vision-policy checkpoint (the paper's pi_v) | scripted | random
p: 0.1                    # probability of executing a uniform action from [-1, 1]^6 instead (the paper's p)
sample: true              # the policy samples its TanhNormal (the paper's a ~ pi_v(o)); false: its mode
split: train              # train (bodies 0-35, 45-53; 30-35 validate the model) | heldout (36-44, reporting only)
size: cpu                 # smoke (8 trajectories) | cpu (9 bodies x 5 garments x 4 regions = 180) | paper (900: 225 per region); heldout: 4 | 60 | 180
bodies: null              # bodies of the split to use instead of the size's, e.g. [0, 1, 30]
regions: [0, 1, 2, 3]     # arm-pose regions (forward, bent, abducted, lowered)
garments: [gown, cardigan_1, cardigan_2, cardigan_3, cardigan_4]
elastic_scales: null      # garment spring scales, one per trajectory in turn (the elastic family); null: 1.0
num_envs: 16              # trajectories stepped together (one round, one chunk on disk)
seed: 0
out: null                 # the dataset folder; null: <hydra run dir>/dataset
resume: false             # continue an interrupted collection (<out>.partial)
progress: true
