"""Multimodal Policy (the paper's Sec. V-A): SAC on vision and force, pretrained in sim A,
fine-tuned in sim B with a force penalty in its reward.

The policy is a head (:mod:`fcvp_rl.heads`, ``"multimodal"``) over the frozen vision
policy's gripper-point feature and the wrist force history; it starts as ``pi_v``
itself and learns how the force should change the action
(``fcvp-rl train method=multimodal env=sim_b``, :mod:`fcvp_rl.finetune`). Acting, the
env runs ``pi_v``'s encoder (:class:`~fcvp_rl.transforms.vision.VisionFeatures`) and the
head executes its mode.
"""

from __future__ import annotations

from dataclasses import dataclass

from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase, TransformedEnv

from fcvp_rl.baselines.registry import Method, Training, register_method
from fcvp_rl.baselines.vision_only import ModeActor, load_actor


@dataclass
class HeadMethod(Method):
    """A head trained by :mod:`fcvp_rl.finetune` behind the frozen vision policy.

    Args:
        policy_path: the vision policy checkpoint (``vision_only``'s ``policy.pt``).
        checkpoint_path: the trained head (``policy.pt`` of ``fcvp-rl train
            method=<name>``).
    """

    training_keys = ("head", "force_weight")

    policy_path: str | None = None
    checkpoint_path: str | None = None

    residual_scale = None  # a residual method's reach; None: the head's action is executed

    def wrap_env(self, env: EnvBase) -> EnvBase:
        from fcvp_rl.finetune import vision_transforms

        transforms = vision_transforms(load_actor(self.policy_path, env), self.residual_scale)
        return TransformedEnv(env, transforms, auto_unwrap=False)

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        if self.checkpoint_path is None:
            raise ValueError(
                f"set checkpoint_path: the head trained by fcvp-rl train method={self.name}"
            )
        from fcvp_rl.heads import load_head_actor

        return ModeActor(load_head_actor(self.checkpoint_path, str(env.device)))

    def used_sim_b_trajectories(self) -> int | None:
        if self.checkpoint_path is None:
            return None
        from fcvp_rl.checkpoint import load_checkpoint

        episodes = load_checkpoint(self.checkpoint_path, "sac")["meta"].get("episodes")
        return None if episodes is None else int(episodes)


@register_method("multimodal")
@dataclass
class Multimodal(HeadMethod):
    """SAC on the vision feature and the force history, pretrained in sim A, fine-tuned
    in sim B with a force penalty (``force_weight`` per newton above ``tau``)."""

    training = Training(
        sims=("sim_a", "sim_b"),
        data="SAC from pi_v's weights: sim A, then sim-B interaction, force penalty in reward",
        sim_b_trajectories=7987,  # the paper's table
        uses=("vision_only",),
    )


__all__ = ["HeadMethod", "Multimodal"]
