# @package _global_
# A person who does not hold still (the paper assumes a static arm and names motion as
# future work): every row on the held-out schedule with the partial view of the arm (what
# the camera sees: arm_view=partial) and one arm motion family each (envs/motion.py):
# none, drift (a slow drift to another pose of the region), lift (a sudden lift or
# withdrawal) and tremor. FCVP's force model as trained (on a still arm), then retrained
# on sim-B data collected with the arm drifting (study.collect: the committed vision
# policy, p = 0.1, the study's own data), against Vision Only and the converged heads: the
# SAC-Lagrangian head and the multimodal head (its seed 0 below, while figure.yaml keeps the
# early-stopped head until the figure moves to the converged seeds).
#   fcvp-rl figure +study=moving_arm 'seeds=[0,1,2]' hydra.run.dir=results/moving_arm_cpu
# Run it from the repository root (the parts' paths are checkpoints' relative paths).
methods: []
checkpoints:
  multimodal: results/heads_cpu/multimodal/s0/policy.pt
env:                      # the options the rows set, at the env's defaults
  arm_view: full
  motion: none
variants:
  fcvp_none: {method: fcvp, env: {arm_view: partial}}
  fcvp_drift: {method: fcvp, env: {arm_view: partial, motion: drift}}
  fcvp_lift: {method: fcvp, env: {arm_view: partial, motion: lift}}
  fcvp_tremor: {method: fcvp, env: {arm_view: partial, motion: tremor}}
  fcvp_moving_none: {method: fcvp, parts: {force_model: force_model_moving}, env: {arm_view: partial}}
  fcvp_moving_drift: {method: fcvp, parts: {force_model: force_model_moving}, env: {arm_view: partial, motion: drift}}
  fcvp_moving_lift: {method: fcvp, parts: {force_model: force_model_moving}, env: {arm_view: partial, motion: lift}}
  fcvp_moving_tremor: {method: fcvp, parts: {force_model: force_model_moving}, env: {arm_view: partial, motion: tremor}}
  vision_only_none: {method: vision_only, env: {arm_view: partial}}
  vision_only_drift: {method: vision_only, env: {arm_view: partial, motion: drift}}
  vision_only_lift: {method: vision_only, env: {arm_view: partial, motion: lift}}
  vision_only_tremor: {method: vision_only, env: {arm_view: partial, motion: tremor}}
  multimodal_safe_rl_none: {method: multimodal_safe_rl, env: {arm_view: partial}}
  multimodal_safe_rl_drift: {method: multimodal_safe_rl, env: {arm_view: partial, motion: drift}}
  multimodal_safe_rl_lift: {method: multimodal_safe_rl, env: {arm_view: partial, motion: lift}}
  multimodal_safe_rl_tremor: {method: multimodal_safe_rl, env: {arm_view: partial, motion: tremor}}
  multimodal_none: {method: multimodal, env: {arm_view: partial}}
  multimodal_drift: {method: multimodal, env: {arm_view: partial, motion: drift}}
  multimodal_lift: {method: multimodal, env: {arm_view: partial, motion: lift}}
  multimodal_tremor: {method: multimodal, env: {arm_view: partial, motion: tremor}}
paper: false
study:
  name: moving_arm
  collect: [+env.motion=drift, +env.arm_view=partial]  # the retrained model's sim-B data: a drifting arm
  parts:
    force_model_moving: []
  curves:
    FCVP (still-arm model): {x: &families [none, drift, lift, tremor], rows: [fcvp_none, fcvp_drift, fcvp_lift, fcvp_tremor]}
    FCVP (moving-arm model): {x: *families, rows: [fcvp_moving_none, fcvp_moving_drift, fcvp_moving_lift, fcvp_moving_tremor]}
    Vision Only: {x: *families, rows: [vision_only_none, vision_only_drift, vision_only_lift, vision_only_tremor]}
    SAC-Lagrangian: {x: *families, rows: [multimodal_safe_rl_none, multimodal_safe_rl_drift, multimodal_safe_rl_lift, multimodal_safe_rl_tremor]}
    Multimodal: {x: *families, rows: [multimodal_none, multimodal_drift, multimodal_lift, multimodal_tremor]}
  metrics: [paper.force_violation, paper.dressed_ratio, robot.force_violation, robot.stop]
