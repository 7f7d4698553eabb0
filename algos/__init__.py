"""Learning algorithms on TorchRL, installed as ``fcvp_rl.algos``.

It will hold SAC, SAC-Lagrangian (a TorchRL ``LossModule``), residual-policy SAC
and the supervised training of the force dynamics model. See DESIGN.md,
section 6.
"""
