# Vision with Random Actions: the vision policy (vision_only's) with each action replaced
# by a uniform one on [-1, 1]^6 with probability uniform_prob; the distribution the force
# model's sim-B data is collected with. Trains nothing of its own.
#   fcvp-rl eval method=vision_random method.policy_path=results/vision_only_cpu/policy.pt
name: vision_random
policy_path: null         # the vision policy checkpoint (policy.pt of fcvp-rl train method=vision_only)
uniform_prob: 0.1         # p: the paper's 0.1
seed: ${seed}             # seed of the uniform actions: the run's
