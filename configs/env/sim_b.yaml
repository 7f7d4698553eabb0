# Sim B: the stand-in for the real world, where the force model learns and methods are tested.
# `physics` multiplies or replaces the garment's own parameters (envs/garments.py); the
# env options (tau, horizon, history, ...) are the ones both sets share, _common.yaml.
defaults:
  - _common
  - _self_
physics:
  name: sim_b
  stiffness_scale: 1.8     # x the garment's stretch and bend moduli
  density_scale: 1.5       # x the garment's areal density (mass)
  damping: 1.5             # 1/s
  friction_static: 0.8
  friction_dynamic: 0.65
  grip_stiffness: 300.0    # N/m, the robot's impedance
  grip_damping: 12.0       # N s/m
