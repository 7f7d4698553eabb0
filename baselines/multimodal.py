"""Multimodal Policy (the paper's Sec. V-A): SAC on vision and force, pretrained in sim A,
fine-tuned in sim B with a force penalty in its reward.

The policy is a head (:mod:`fcvp_rl.models.heads`, ``"multimodal"``) over the frozen vision
policy's gripper-point feature and the wrist force history; it starts as ``pi_v``
itself and learns how the force should change the action
(``fcvp-rl train method=multimodal env=sim_b``: :func:`~fcvp_rl.training.heads.train_head`).
Acting, the env runs ``pi_v``'s encoder
(:class:`~fcvp_rl.transforms.vision.VisionFeatures`) and the head executes its mode.
"""

from __future__ import annotations

from dataclasses import dataclass

from fcvp_rl.baselines.registry import Training, register_method
from fcvp_rl.baselines.sim_b_heads import HEAD_TRAINER, HeadMethod
from fcvp_rl.core.paper import sim_b_trajectories


@register_method("multimodal")
@dataclass
class Multimodal(HeadMethod):
    """SAC on the vision feature and the force history, pretrained in sim A, fine-tuned
    in sim B with a force penalty (``force_weight`` per newton above ``tau``)."""

    training = Training(
        sims=("sim_a", "sim_b"),
        data="SAC from pi_v's weights: sim A, then sim-B interaction, force penalty in reward",
        sim_b_trajectories=sim_b_trajectories("multimodal"),
        uses=("vision_only",),
        trainer=HEAD_TRAINER,
    )
    head_kind = "multimodal"
    pretrained = True
    constrained = False


__all__ = ["Multimodal"]
