# @package _global_
# The paper's generalization study over garment elasticity (its Sec. VI-D): 50 spring
# scales evenly spread over [0.3, 1.5] (the env's elastic_scale, a factor on the garment's
# stiffness); the force model is trained on sim-B data of 40 of them and FCVP is tested on
# those (seen) and on the 10 others (unseen, every fifth, interleaved); Vision Only on both.
# The paper: FCVP's violation rises from 2.21 (seen) to 4.13 (unseen), a vision policy's is 38.8.
#   fcvp-rl figure +study=elasticity hydra.run.dir=results/elasticity_cpu
# Collects its own sim-B data (the committed vision policy, one seen scale per trajectory
# in turn) and trains the force model on it, into <run>/train/; each row's held-out
# episodes take its scales in turn.
methods: []
study:
  name: elasticity
  seen: &seen [0.3, 0.3245, 0.3735, 0.398, 0.4224, 0.4469, 0.4959, 0.5204, 0.5449, 0.5694, 0.6184, 0.6429, 0.6673, 0.6918, 0.7408, 0.7653, 0.7898, 0.8143, 0.8633, 0.8878, 0.9122, 0.9367, 0.9857, 1.0102, 1.0347, 1.0592, 1.1082, 1.1327, 1.1571, 1.1816, 1.2306, 1.2551, 1.2796, 1.3041, 1.3531, 1.3776, 1.402, 1.4265, 1.4755, 1.5]
  unseen: &unseen [0.349, 0.4714, 0.5939, 0.7163, 0.8388, 0.9612, 1.0837, 1.2061, 1.3286, 1.451]
  collect: ["elastic_scales=${study.seen}"]   # the study's own sim-B data: the seen scales only
  parts:
    force_model_elastic: []
  curves:
    FCVP: {x: [seen, unseen], rows: [fcvp_seen, fcvp_unseen]}
    Vision Only: {x: [seen, unseen], rows: [vision_only_seen, vision_only_unseen]}
  metrics: [paper.force_violation, paper.dressed_ratio, robot.force_violation, robot.dressed_ratio]
variants:
  fcvp_seen: {method: fcvp, parts: {force_model: force_model_elastic}, elastic_scales: *seen}
  fcvp_unseen: {method: fcvp, parts: {force_model: force_model_elastic}, elastic_scales: *unseen}
  vision_only_seen: {method: vision_only, elastic_scales: *seen}
  vision_only_unseen: {method: vision_only, elastic_scales: *unseen}
paper: false
