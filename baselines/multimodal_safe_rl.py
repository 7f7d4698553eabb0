"""Multimodal Safe RL (the paper's Sec. V-A): SAC-Lagrangian on vision and force, with the
force violation as the constrained cost; pretrained in sim A, fine-tuned in sim B.

The same head as Multimodal (:mod:`fcvp_rl.models.heads`), trained with
:class:`~fcvp_rl.algos.sac_lagrangian.SACLagrangianLoss`: a cost critic on the env's
``cost`` (``max(0, f - tau)``) and a learned multiplier that holds the expected cost
under ``cost_limit`` newtons per step. ``fcvp-rl train method=multimodal_safe_rl
env=sim_b`` trains it (:func:`~fcvp_rl.training.heads.train_head`).
"""

from __future__ import annotations

from dataclasses import dataclass

from fcvp_rl.baselines.registry import Training, register_method
from fcvp_rl.baselines.sim_b_heads import HEAD_TRAINER, HeadMethod
from fcvp_rl.core.paper import sim_b_trajectories


@register_method("multimodal_safe_rl")
@dataclass
class MultimodalSafeRL(HeadMethod):
    """SAC-Lagrangian on the vision feature and the force history."""

    training = Training(
        sims=("sim_a", "sim_b"),
        data="SAC-Lagrangian from pi_v's weights: sim A, then sim-B interaction, cost = violation",
        sim_b_trajectories=sim_b_trajectories("multimodal_safe_rl"),
        uses=("vision_only",),
        trainer=HEAD_TRAINER,
    )
    head_kind = "multimodal"
    pretrained = True
    # SAC-Lagrangian: twin cost critics on the env's cost and a learned multiplier
    # (fcvp_rl.algos.sac_lagrangian.SACLagrangianLoss, through train_sac's cost_critic)
    constrained = True


__all__ = ["MultimodalSafeRL"]
