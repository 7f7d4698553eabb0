# @package _global_
# The paper's system analysis (its Sec. VI-C): how often FCVP finds no feasible candidate
# and how long a decision takes, against the number of candidates K and the feasibility
# margin (feasible: predicted force <= tau - margin), on the figure's protocol.
#   fcvp-rl figure +study=system hydra.run.dir=results/system_cpu
# Trains nothing: the committed vision policy and force model (checkpoints of figure.yaml).
methods: [fcvp]            # K = 64, margin 0: the paper's setting
variants:
  fcvp_k16: {method: fcvp, num_candidates: 16}
  fcvp_k256: {method: fcvp, num_candidates: 256}
  fcvp_k1024: {method: fcvp, num_candidates: 1024}
  fcvp_margin_05: {method: fcvp, margin: 0.5}
  fcvp_margin_1: {method: fcvp, margin: 1.0}
paper: false
study:
  name: system
  curves:                  # option -> its values and the rows that run them
    K: {x: [16, 64, 256, 1024], rows: [fcvp_k16, fcvp, fcvp_k256, fcvp_k1024]}
    margin (N): {x: [0.0, 0.5, 1.0], rows: [fcvp, fcvp_margin_05, fcvp_margin_1]}
  metrics: [fcvp.infeasible_ratio, fcvp.decision_time_s, paper.force_violation, paper.dressed_ratio]
