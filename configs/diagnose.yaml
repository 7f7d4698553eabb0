# fcvp-rl diagnose force_model=<ckpt>: a force model's predictions against the simulator's
# (fcvp_rl.engine.diagnose). At states of the vision policy's rollouts (its mode) on a fixed
# schedule, K candidates drawn as FCVP draws them are scored by the model and executed by
# the oracle (the true next force); writes metrics.json, card.md and two plots to hydra's
# run folder. Every key is declared here, so a misspelt one is an error.
defaults:
  - env: sim_b           # physics set, configs/env/<name>.yaml: its physics and env options (env.tau=2.0, +env.substeps=20)
  - _self_
force_model: ???         # the force dynamics model checkpoint under test
policy: results/vision_only_cpu/policy.pt   # the vision policy whose rollouts give the states
split: heldout           # heldout (bodies 36-44) | train (bodies 0-35, 45-53)
size: smoke              # schedule size: smoke | cpu | paper (fcvp_rl.engine.splits)
regions: [0, 1, 2, 3]
garments: [gown, cardigan_1, cardigan_2, cardigan_3, cardigan_4]
num_envs: 4              # episodes stepped together
every: 10                # steps between two sampled states of an episode (the first at step 0)
num_candidates: 16       # K: candidates per state, each executed by the oracle
uniform_prob: 0.1        # p of the candidate mixture, as FCVP's
tau: null                # feasibility threshold; null: the env's own (env.tau)
seed: 0                  # env seed (point cloud noise) and the candidates' seed
