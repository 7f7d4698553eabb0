"""fcvp-rl: Force-Constrained Visual Policy (Sun et al., RA-L 2024) on TorchRL.

A point-cloud SAC policy trained in one simulator, a force dynamics model learned
in a second one, and a random-shooting action filter that keeps the predicted
force under a threshold, on a batched XPBD cloth solver inside SAPIEN scenes.

Subpackages: :mod:`fcvp_rl.envs` (the dressing simulation), :mod:`fcvp_rl.algos`
(learning algorithms), :mod:`fcvp_rl.baselines` (the compared methods). The
``fcvp-rl`` command line lives in :mod:`fcvp_rl.cli`.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
