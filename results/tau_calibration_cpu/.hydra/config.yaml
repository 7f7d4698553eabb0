data: /work/data/sim_b_cpu
percentile: 90
