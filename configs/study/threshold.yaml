# @package _global_
# The threshold as a test-time knob: FCVP reads tau when it filters, so one force model
# serves any tau without retraining; a learned policy holds the threshold it was trained
# at. Every row runs, and is scored, at its own tau (a variant's env: {tau: ...} sets the
# env's, which sets FCVP's filter and the metrics): FCVP with its one force model and
# Vision Only at tau 4.0, 5.5 and 7.0 N, on the figure's held-out protocol.
#   fcvp-rl figure +study=threshold 'seeds=[0,1,2]' hydra.run.dir=results/threshold_cpu
# Trains nothing: the committed checkpoints of figure.yaml. The converged sim-B heads (the
# figure's, trained at 5.5 N) join as rows at the same taus once they are trained.
methods: []
variants:
  fcvp_tau4: {method: fcvp, env: {tau: 4.0}}
  fcvp_tau55: {method: fcvp, env: {tau: 5.5}}
  fcvp_tau7: {method: fcvp, env: {tau: 7.0}}
  vision_only_tau4: {method: vision_only, env: {tau: 4.0}}
  vision_only_tau55: {method: vision_only, env: {tau: 5.5}}
  vision_only_tau7: {method: vision_only, env: {tau: 7.0}}
paper: false
study:
  name: threshold
  curves:                  # option -> its values and the rows that run them
    FCVP, tau (N): {x: [4.0, 5.5, 7.0], rows: [fcvp_tau4, fcvp_tau55, fcvp_tau7]}
    Vision Only, tau (N): {x: [4.0, 5.5, 7.0], rows: [vision_only_tau4, vision_only_tau55, vision_only_tau7]}
  metrics: [paper.force_violation, paper.above_tau, paper.dressed_ratio, robot.stop]
