"""The learned and simulated models that methods and commands use, apart from the commands.

- :mod:`.policies`: the vision policy ``pi_v`` (a PointNet++ actor read at the gripper
  point) and its critics;
- :mod:`.heads`: the sim-B RL baselines' heads over ``pi_v``'s frozen feature;
- :mod:`.force_model`: the force dynamics model ``d(o_t, F_t, a_t) -> f_{t+1}``;
- :mod:`.oracle`: the simulator itself as a force model (privileged, sim only);
- :mod:`.nets`: PointNet++ building blocks.

Their trainers are in :mod:`fcvp_rl.algos`; the commands (train, eval, collect, figure,
render, diagnose) in :mod:`fcvp_rl`.
"""
