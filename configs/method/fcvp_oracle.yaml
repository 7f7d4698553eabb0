# FCVP with the oracle force model (privileged, sim only): the vision policy (vision_only's)
# behind FCVP's filter, each candidate executed in a shadow copy of the simulator and its
# true force held to tau (fcvp_rl.models.oracle.SimulatorForceModel): the upper bound of a better
# force model at the same K.
#   fcvp-rl eval method=fcvp_oracle method.policy_path=... env=sim_b
name: fcvp_oracle
policy_path: null         # the vision policy checkpoint (policy.pt of fcvp-rl train method=vision_only)
tau: null                 # force threshold; null: the env's own (env.tau, the threshold of its metrics)
num_candidates: 16        # K: candidates per step, each one shadow-env slot per env
uniform_prob: 0.1         # p: probability that a candidate is uniform on [-1, 1]^6 (else from the policy)
margin: 0.0               # feasible means true force <= tau - margin
resample_rounds: 1        # R: rounds of K candidates while none is feasible (1: the paper's)
lookahead: 1              # H: a candidate's force is the largest over it and H - 1 steps of the policy's mode
shadow_slots: null        # slots of the shadow env; null: num_envs x num_candidates (one batched step)
seed: ${seed}             # seed of the candidates: the run's
