"""Force Residual Policy (the paper's Sec. V-A): a residual SAC policy on vision and force,
trained in sim B on top of the frozen vision policy.

The env executes ``clip(pi_v's mode + residual_scale * delta, -1, 1)``
(:class:`~fcvp_rl.transforms.vision.ResidualAction`), where ``delta`` is the head's
action (:mod:`fcvp_rl.models.heads`, ``"residual"``: the feature, the force history and
``pi_v``'s action in, a zero residual to start). ``fcvp-rl train method=force_residual
env=sim_b`` trains it (:func:`~fcvp_rl.training.heads.train_head`).
"""

from __future__ import annotations

from dataclasses import dataclass

from fcvp_rl.baselines.registry import Training, register_method
from fcvp_rl.baselines.sim_b_heads import HEAD_TRAINER, HeadMethod
from fcvp_rl.core.paper import sim_b_trajectories


@register_method("force_residual")
@dataclass
class ForceResidual(HeadMethod):
    """A residual on ``pi_v``'s action from vision and force, learned in sim B.

    Args:
        residual_scale: the residual's reach per action component.
    """

    training = Training(
        sims=("sim_b",),
        data="residual SAC on top of the frozen pi_v, sim-B interaction",
        sim_b_trajectories=sim_b_trajectories("force_residual"),
        uses=("vision_only",),
        trainer=HEAD_TRAINER,
    )
    head_kind = "residual"
    pretrained = False  # sim B only
    constrained = False

    residual_scale: float  # its value lives in configs/method/force_residual.yaml only

    def executed_reach(self) -> float:
        return self.residual_scale


__all__ = ["ForceResidual"]
