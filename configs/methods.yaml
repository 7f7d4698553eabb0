# fcvp-rl methods: list the registered methods (fcvp_rl.baselines) and how each trains.
{}
