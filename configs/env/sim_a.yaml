# Sim A: the simulator the vision policy trains in (the paper's "simulation").
# `physics` multiplies or replaces the garment's own parameters (envs/garments.py); the
# env options (tau, horizon, history, ...) are the ones both sets share, _common.yaml.
# (results/vision_only_cpu/card.md was measured at the earlier tau = 1 N.)
defaults:
  - _common
  - _self_
physics:
  name: sim_a
  stiffness_scale: 1.0     # x the garment's stretch and bend moduli
  density_scale: 1.0       # x the garment's areal density (mass)
  damping: 0.5             # 1/s
  friction_static: 0.5
  friction_dynamic: 0.4
  grip_stiffness: 200.0    # N/m, the robot's impedance
  grip_damping: 12.0       # N s/m
