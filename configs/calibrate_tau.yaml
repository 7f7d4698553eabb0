# fcvp-rl calibrate-tau: the force threshold tau from collected sim-B data (fcvp-rl collect):
# the `percentile` of per-step force in the trajectories that never passed the safety
# limit, on training bodies. Prints the percentiles; writes tau.json to hydra's run folder.
#   fcvp-rl calibrate-tau data=data/sim_b_cpu hydra.run.dir=results/tau_calibration_cpu
data: null                # a dataset folder written by fcvp-rl collect (training bodies)
percentile: 90            # the rule's percentile (the paper: successful, safe trials)
