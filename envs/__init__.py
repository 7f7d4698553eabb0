"""The dressing simulation, installed as ``fcvp_rl.envs``.

It will hold the batched torch XPBD cloth solver (:mod:`fcvp_rl.envs.cloth`),
the procedural bodies and garments, the sensors (point cloud, end-effector and
arm forces), the batched TorchRL ``EnvBase``, the ManiSkill-style env registry
(``make_env``, ``register_env``) and the gymnasium registration
(``fcvp_rl/Dressing-v0``). See DESIGN.md, section 5.
"""
