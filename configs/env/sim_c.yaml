# Sim C: a third domain (a new person and garment), for adaptation from a few trajectories:
# as far from sim B as sim B is from sim A, parameter by parameter (the same factor, or the
# same step for friction), in directions chosen so that C is not B's extrapolation from A:
# a stiffer and heavier garment (on as B is from A), damping back down (B's 3x undone), a
# grippier body (+0.3, as A to B) and a softer grasp (B's 1.5x undone). Nothing was tuned
# on it. Its bodies and splits are sim B's: held-out 36-44 report, training bodies adapt.
defaults:
  - _common
  - _self_
physics:
  name: sim_c
  stiffness_scale: 3.24    # x the garment's stretch and bend moduli: sim B's 1.8, x1.8
  density_scale: 2.25      # x the garment's areal density: sim B's 1.5, x1.5
  damping: 0.5             # 1/s: sim B's 1.5, /3
  friction_static: 1.1     # sim B's 0.8, +0.3
  friction_dynamic: 0.9    # sim B's 0.65, +0.25
  grip_stiffness: 200.0    # N/m: sim B's 300, /1.5
  grip_damping: 12.0       # N s/m, as in A and B
