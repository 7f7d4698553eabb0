"""Learning algorithms on TorchRL, installed as ``fcvp_rl.algos``.

:mod:`~fcvp_rl.algos.dagger` (distilling the scripted teacher into the vision policy),
:mod:`~fcvp_rl.algos.sac` (SAC from TorchRL parts, with a frozen-encoder mode and a
behaviour-cloning term), :mod:`~fcvp_rl.algos.teacher` (the imitation loss both share
and a label transform) and :mod:`~fcvp_rl.algos.force_model` (supervised training of
the force dynamics model). SAC-Lagrangian and residual-policy SAC are to come. See
DESIGN.md, section 6.
"""
