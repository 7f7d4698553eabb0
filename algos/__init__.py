"""Learning algorithms on TorchRL, installed as ``fcvp_rl.algos``.

:mod:`~fcvp_rl.algos.dagger` (distilling the scripted teacher into the vision policy),
:mod:`~fcvp_rl.algos.sac` (SAC from TorchRL parts, with a frozen-encoder mode and a
behaviour-cloning term), :mod:`~fcvp_rl.algos.teacher` (the imitation loss both share
and a label transform) and :mod:`~fcvp_rl.algos.force_regression` (supervised training of
the force dynamics model) and :mod:`~fcvp_rl.algos.sac_lagrangian` (SAC-Lagrangian as a
TorchRL ``LossModule``; :func:`~fcvp_rl.algos.sac.train_sac` trains with it when given a
cost critic). Residual-policy SAC is SAC on a residual head behind
:class:`~fcvp_rl.transforms.vision.ResidualAction` (:mod:`fcvp_rl.baselines.sim_b_heads`). See
docs/architecture.md.
"""
