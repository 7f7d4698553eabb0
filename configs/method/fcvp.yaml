# FCVP: the vision policy (vision_only's, sim A) behind the force-constrained action filter
# (fcvp_rl.transforms.FCVPTransform) with the force dynamics model learned in sim B.
#   fcvp-rl eval method=fcvp method.policy_path=... method.force_model_path=...
name: fcvp
policy_path: null         # the vision policy checkpoint (policy.pt of fcvp-rl train method=vision_only)
force_model_path: null    # the force dynamics model checkpoint
proposal_path: null       # a sim-B head (multimodal, multimodal_safe_rl policy.pt) whose distribution the filter samples instead of pi_v's
tau: null                 # force threshold; null: the env's own (env.tau, the threshold of its metrics)
num_candidates: 64        # K: candidates per step (and per resampling round)
uniform_prob: 0.1         # p: probability that a candidate is uniform on [-1, 1]^6 (else from the policy)
margin: 0.0               # feasible means predicted force <= tau - margin (a buffer for model error)
kappa: null               # with an ensemble: feasible means mean + kappa * std <= tau - margin
resample_rounds: 1        # R: rounds of K candidates while none is feasible (1: the paper's)
seed: ${seed}             # seed of the candidates: the run's
