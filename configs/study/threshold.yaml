# @package _global_
# The threshold as a test-time knob: FCVP reads tau when it filters, so one force model
# serves any tau without retraining; a learned policy holds the threshold it was trained
# at. Every row runs, and is scored, at its own tau (a variant's env: {tau: ...} sets the
# env's, which sets FCVP's filter and the metrics): FCVP with its one force model and
# Vision Only at tau 4.0, 5.5 and 7.0 N, on the figure's held-out protocol.
#   fcvp-rl figure +study=threshold 'seeds=[0,1,2]' hydra.run.dir=results/threshold_cpu
# Trains nothing: the committed checkpoints of figure.yaml. The SAC-Lagrangian head,
# trained to convergence at 5.5 N (its cost limit), is evaluated at the same taus, alone
# and under FCVP's filter (its action distribution as the proposal); so is the multimodal
# head (SAC with a force penalty), converged at 5.5 N: its seed 0 below, while figure.yaml
# keeps the early-stopped head until the figure moves to the converged seeds. The residual
# head joins once it is trained to convergence.
methods: []
checkpoints:
  multimodal: results/heads_cpu/multimodal/s0/policy.pt
variants:
  fcvp_tau4: {method: fcvp, env: {tau: 4.0}}
  fcvp_tau55: {method: fcvp, env: {tau: 5.5}}
  fcvp_tau7: {method: fcvp, env: {tau: 7.0}}
  vision_only_tau4: {method: vision_only, env: {tau: 4.0}}
  vision_only_tau55: {method: vision_only, env: {tau: 5.5}}
  vision_only_tau7: {method: vision_only, env: {tau: 7.0}}
  multimodal_safe_rl_tau4: {method: multimodal_safe_rl, env: {tau: 4.0}}
  multimodal_safe_rl_tau55: {method: multimodal_safe_rl, env: {tau: 5.5}}
  multimodal_safe_rl_tau7: {method: multimodal_safe_rl, env: {tau: 7.0}}
  fcvp_over_safe_rl_tau4: {method: fcvp, env: {tau: 4.0}, parts: {proposal_path: multimodal_safe_rl}}
  fcvp_over_safe_rl_tau55: {method: fcvp, env: {tau: 5.5}, parts: {proposal_path: multimodal_safe_rl}}
  fcvp_over_safe_rl_tau7: {method: fcvp, env: {tau: 7.0}, parts: {proposal_path: multimodal_safe_rl}}
  multimodal_tau4: {method: multimodal, env: {tau: 4.0}}
  multimodal_tau55: {method: multimodal, env: {tau: 5.5}}
  multimodal_tau7: {method: multimodal, env: {tau: 7.0}}
  fcvp_over_multimodal_tau4: {method: fcvp, env: {tau: 4.0}, parts: {proposal_path: multimodal}}
  fcvp_over_multimodal_tau55: {method: fcvp, env: {tau: 5.5}, parts: {proposal_path: multimodal}}
  fcvp_over_multimodal_tau7: {method: fcvp, env: {tau: 7.0}, parts: {proposal_path: multimodal}}
paper: false
study:
  name: threshold
  curves:                  # option -> its values and the rows that run them
    FCVP, tau (N): {x: [4.0, 5.5, 7.0], rows: [fcvp_tau4, fcvp_tau55, fcvp_tau7]}
    Vision Only, tau (N): {x: [4.0, 5.5, 7.0], rows: [vision_only_tau4, vision_only_tau55, vision_only_tau7]}
    SAC-Lagrangian, tau (N): {x: [4.0, 5.5, 7.0], rows: [multimodal_safe_rl_tau4, multimodal_safe_rl_tau55, multimodal_safe_rl_tau7]}
    FCVP over SAC-Lagrangian, tau (N): {x: [4.0, 5.5, 7.0], rows: [fcvp_over_safe_rl_tau4, fcvp_over_safe_rl_tau55, fcvp_over_safe_rl_tau7]}
    Multimodal, tau (N): {x: [4.0, 5.5, 7.0], rows: [multimodal_tau4, multimodal_tau55, multimodal_tau7]}
    FCVP over Multimodal, tau (N): {x: [4.0, 5.5, 7.0], rows: [fcvp_over_multimodal_tau4, fcvp_over_multimodal_tau55, fcvp_over_multimodal_tau7]}
  metrics: [paper.force_violation, paper.above_tau, paper.dressed_ratio, robot.stop]
