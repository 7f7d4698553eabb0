"""The RL baselines that learn from sim-B interaction: :class:`HeadMethod` (its trainer is
:func:`fcvp_rl.training.heads.train_head`).

``multimodal``, ``force_residual`` and ``multimodal_safe_rl`` (one file each in
``baselines/``, each a :class:`HeadMethod` that says its head kind, whether it is
pretrained in sim A and whether it is constrained) start from the shipped
vision policy ``pi_v`` and train a head (:mod:`fcvp_rl.models.heads`) over its frozen
gripper-point feature and the wrist force history, with SAC
(:func:`fcvp_rl.algos.sac.train_sac`) or SAC-Lagrangian (a cost critic on the env's
``cost``). The PointNet++ runs once per env step inside the env
(:class:`~fcvp_rl.transforms.vision.VisionFeatures`), so the replay buffer holds
features: the frozen-encoder mode that makes RL affordable on a CPU.

Stages, each a block of the method's budget (``budgets.<scale>`` of its
``configs/method/<name>.yaml``):

1. ``pretrain`` (multimodal, safe RL): SAC in sim A, training bodies;
   ``total_frames: 0`` skips it (the head then starts as ``pi_v`` itself).
2. ``finetune``: SAC in sim B (``env=sim_b``), training bodies, until the convergence
   rule stops it (:class:`~fcvp_rl.algos.sac.Convergence`, ``patience``) or the frame
   cap. Its episodes are the method's sim-B trajectories.

With ``sac.bc_weight > 0`` the actor's loss gains ``bc_weight`` times the negative
log-likelihood of ``pi_v``'s action (multimodal heads) or of a zero residual
(:class:`~fcvp_rl.transforms.vision.AnchorAction`): an anchor to the pretrained policy
that small fine-tuning budgets need (plain SAC on a fresh critic first undoes it).

Validation (best checkpoint, convergence) runs a small fixed schedule of training
bodies in the stage's sim on the paper's protocol (no safety stop: every episode runs
the horizon, as the figure scores it, so a head that snags and pulls on pays for it);
its score is ``dressed ratio - violation / tau``, with its 95% interval over episodes:
a violation of ``tau`` newtons per step costs as much as a whole dressed arm.
Writes ``policy.pt`` (the fine-tuning's best head), ``pretrain/`` and ``finetune/``
(checkpoints, buffers, CSV logs) to the run folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from tensordict.nn import TensorDictModuleBase
from torchrl.envs import Compose, EnvBase, TransformedEnv

from fcvp_rl.baselines.registry import Method
from fcvp_rl.baselines.vision_only import ModeActor, load_actor
from fcvp_rl.core.checkpoint import load_checkpoint
from fcvp_rl.models.heads import load_head_actor
from fcvp_rl.models.policies import VISION_ACTION_KEY
from fcvp_rl.transforms.vision import AnchorAction, ResidualAction, VisionFeatures

COST_VALUE_KEY = "state_action_cost_value"

HEAD_TRAINER = "fcvp_rl.training.heads:train_head"
"""Every head's trainer (``Training.trainer``)."""


@dataclass
class HeadMethod(Method):
    """A head trained by :meth:`train` behind the frozen vision policy.

    Subclasses set ``head_kind`` (``"multimodal"``: ``pi_v``'s output layer plus a force
    branch; ``"residual"``: a residual on ``pi_v``'s action), ``pretrained`` (a sim-A
    stage before sim B) and ``constrained`` (SAC-Lagrangian on the env's ``cost``).

    Args:
        policy_path: the vision policy checkpoint (``vision_only``'s ``policy.pt``).
        checkpoint_path: the trained head (``policy.pt`` of ``fcvp-rl train
            method=<name>``).
    """

    head_kind: ClassVar[str] = "multimodal"
    pretrained: ClassVar[bool] = True
    constrained: ClassVar[bool] = False
    training_keys = ("head", "force_weight")

    # the values live in each head's configs/method/<name>.yaml only (make_method fills them)
    policy_path: str | None
    checkpoint_path: str | None

    def executed_reach(self) -> float | None:
        """A residual head's reach per action component (its ``residual_scale``); ``None``:
        the head's action is executed as it is.

        A method, not a class attribute: a field named like an inherited attribute would
        take that attribute as its default.
        """
        return None

    def wrap_env(self, env: EnvBase) -> EnvBase:
        transforms = vision_transforms(load_actor(self.policy_path, env), self.executed_reach())
        return TransformedEnv(env, transforms, auto_unwrap=False)

    def make_policy(self, env: EnvBase) -> TensorDictModuleBase:
        if self.checkpoint_path is None:
            raise ValueError(
                f"set checkpoint_path: the head trained by fcvp-rl train method={self.name}"
            )

        actor = load_head_actor(self.checkpoint_path, str(env.device), self.executed_reach())
        return ModeActor(actor)

    def _checkpoint_meta(self) -> dict[str, Any]:
        """The head checkpoint's meta (``episodes``, ``frames``, ``training_cost``)."""
        if self.checkpoint_path is None:
            return {}

        return load_checkpoint(self.checkpoint_path, "sac")["meta"]

    def _checkpoint_count(self, key: str) -> int | None:
        value = self._checkpoint_meta().get(key)
        return None if value is None else int(value)

    def used_sim_b_trajectories(self) -> int | None:
        return self._checkpoint_count("episodes")

    def used_sim_b_frames(self) -> int | None:
        return self._checkpoint_count("frames")

    def used_sim_b_cost(self) -> dict[str, float] | None:
        # the fine-tuning's episodes up to the checkpoint (a head checkpointed before the
        # cost was recorded has none)
        return self._checkpoint_meta().get("training_cost")


def vision_transforms(actor, residual_scale: float | None = None, anchor: bool = False) -> Compose:
    """The env transforms a head acts behind: ``pi_v``'s features (and the residual's sum);
    with ``anchor``, the action its behaviour-cloning term pulls it toward."""
    parts = [VisionFeatures(actor)]
    if anchor:
        parts.append(AnchorAction(None if residual_scale is not None else VISION_ACTION_KEY))
    if residual_scale is not None:
        parts.append(ResidualAction(residual_scale))
    return Compose(*parts)


__all__ = ["COST_VALUE_KEY", "HEAD_TRAINER", "HeadMethod", "vision_transforms"]
