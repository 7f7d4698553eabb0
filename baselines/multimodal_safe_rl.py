"""Multimodal Safe RL (the paper's Sec. V-A): SAC-Lagrangian on vision and force, with the
force violation as the constrained cost; pretrained in sim A, fine-tuned in sim B.

The same head as Multimodal (:mod:`fcvp_rl.heads`), trained with
:class:`~fcvp_rl.algos.sac_lagrangian.SACLagrangianLoss`: a cost critic on the env's
``cost`` (``max(0, f - tau)``) and a learned multiplier that holds the expected cost
under ``cost_limit`` newtons per step. ``fcvp-rl train method=multimodal_safe_rl
env=sim_b`` trains it (:mod:`fcvp_rl.finetune`).
"""

from __future__ import annotations

from dataclasses import dataclass

from fcvp_rl.baselines.multimodal import HeadMethod
from fcvp_rl.baselines.registry import Training, register_method


@register_method("multimodal_safe_rl")
@dataclass
class MultimodalSafeRL(HeadMethod):
    """SAC-Lagrangian on the vision feature and the force history."""

    training = Training(
        sims=("sim_a", "sim_b"),
        data="SAC-Lagrangian from pi_v's weights: sim A, then sim-B interaction, cost = violation",
        sim_b_trajectories=8278,  # the paper's table
        uses=("vision_only",),
    )


__all__ = ["MultimodalSafeRL"]
