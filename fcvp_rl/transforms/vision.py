"""Transforms for the baselines fine-tuned in sim B on top of the frozen vision policy.

- :class:`VisionFeatures` runs the frozen vision actor ``pi_v`` on every observation and
  writes its gripper-point feature and its mode action. A policy or critic head reads
  them (with ``force_history``) instead of re-running the PointNet++, so a replay buffer
  stores the features and no SAC update recomputes them (the frozen-encoder mode of
  :func:`fcvp_rl.algos.sac.train_sac`, with the encoder in the env).
- :class:`ResidualAction` executes ``clip(vision_action + scale * action, -1, 1)``: the
  policy's action is a residual on top of ``pi_v``'s (the Force Residual baseline). The
  rollout keeps the residual as ``action`` (what SAC learns), and records the executed
  action as ``executed_action``.
- :class:`AnchorAction` writes what a fine-tuned head's behaviour-cloning term pulls
  it toward: ``pi_v``'s action, or a zero residual.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import Transform
from torchrl.modules import ProbabilisticActor

from fcvp_rl.algos.teacher import TEACHER_KEY
from fcvp_rl.models.policies import (
    CLOUD_KEYS,
    FEATURE_KEY,
    VISION_ACTION_KEY,
    frozen_heads,
    vision_net,
)

EXECUTED_KEY = "executed_action"


class VisionFeatures(Transform):
    """Writes the frozen vision actor's gripper-point feature and mode action.

    Args:
        actor: the vision actor (:func:`fcvp_rl.models.policies.load_policy`); frozen here, and
            run under ``torch.no_grad()`` in eval mode.
        feature_key: where the feature ``(F,)`` goes.
        action_key: where ``pi_v``'s mode action ``tanh(loc)`` ``(6,)`` goes.

    Examples:
        >>> from torchrl.envs import TransformedEnv
        >>> from fcvp_rl.envs import DressingEnv
        >>> from fcvp_rl.models.policies import make_actor
        >>> env = TransformedEnv(DressingEnv(num_envs=2, settle_steps=2),
        ...                      VisionFeatures(make_actor()))
        >>> td = env.reset()
        >>> td["actor_feature"].shape[0], td["vision_action"].shape
        (2, torch.Size([2, 6]))
    """

    def __init__(
        self,
        actor: ProbabilisticActor,
        feature_key: str = FEATURE_KEY,
        action_key: str = VISION_ACTION_KEY,
    ) -> None:
        super().__init__(in_keys=list(CLOUD_KEYS), out_keys=[feature_key, action_key])
        actor = actor.eval().requires_grad_(False)
        encoder, head, _ = frozen_heads(actor)
        self.actor = actor  # registered: .to(device) moves the weights the two views share
        self._encoder, self._head = encoder, head.module[0]
        self.feature_dim = vision_net(actor).net.feature_dim

    @torch.no_grad()
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        td = next_tensordict.select(*CLOUD_KEYS)
        self._encoder(td)
        self._head(td)
        next_tensordict.set(self.out_keys[0], td.get(FEATURE_KEY))
        return next_tensordict.set(self.out_keys[1], td.get("loc").tanh())

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._call(tensordict_reset)

    forward = _call

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = observation_spec.shape, observation_spec.device
        observation_spec[self.out_keys[0]] = Unbounded(
            shape=(*shape, self.feature_dim), device=device
        )
        observation_spec[self.out_keys[1]] = Bounded(-1, 1, shape=(*shape, 6), device=device)
        return observation_spec


class ResidualAction(Transform):
    """Executes ``clip(vision_action + scale * action, -1, 1)``; the residual stays ``action``.

    Needs :class:`VisionFeatures` before it (its ``vision_action``).

    Args:
        scale: the residual's reach: ``action`` in ``[-1, 1]^6`` moves the executed
            action by at most ``scale`` per component.
        vision_key: the base action's key.

    Examples:
        >>> from tensordict import TensorDict
        >>> t = ResidualAction(scale=0.5)
        >>> td = TensorDict(action=torch.ones(1, 6), vision_action=torch.full((1, 6), 0.8),
        ...                 batch_size=[1])
        >>> t.inv(td)["action"][0, 0].item(), td["action"][0, 0].item()
        (1.0, 1.0)
    """

    def __init__(self, scale: float = 0.5, vision_key: str = VISION_ACTION_KEY) -> None:
        if scale <= 0:
            raise ValueError(f"scale must be positive, got {scale}")
        super().__init__(in_keys_inv=["action"], out_keys_inv=["action"])
        self.scale, self.vision_key = float(scale), vision_key

    def executed(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The action the env executes for ``tensordict``'s residual ``action``."""
        base = tensordict.get(self.vision_key)
        return (base + self.scale * tensordict.get("action")).clamp(-1.0, 1.0)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict.set("action", self.executed(tensordict))

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        # ``tensordict`` is the inverse pass's output: its ``action`` is the executed one
        return next_tensordict.set(EXECUTED_KEY, tensordict.get("action").clone())

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        zeros = torch.zeros(*tensordict_reset.batch_size, 6, device=tensordict_reset.device)
        return tensordict_reset.set(EXECUTED_KEY, zeros)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = observation_spec.shape, observation_spec.device
        observation_spec[EXECUTED_KEY] = Bounded(-1, 1, shape=(*shape, 6), device=device)
        return observation_spec


class AnchorAction(Transform):
    """Writes the action a fine-tuned head is anchored to as ``teacher_action``, the key
    of :func:`fcvp_rl.algos.sac.train_sac`'s behaviour-cloning term: ``pi_v``'s action
    (a head that replaces it) or zero (a residual on top of it).

    Args:
        source_key: the key to copy (``vision_action``), or ``None`` for zeros.
    """

    def __init__(self, source_key: str | None = VISION_ACTION_KEY) -> None:
        super().__init__(in_keys=[] if source_key is None else [source_key],
                         out_keys=[TEACHER_KEY])  # fmt: skip
        self.source_key = source_key

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        if self.source_key is None:
            anchor = torch.zeros(*next_tensordict.batch_size, 6, device=next_tensordict.device)
        else:
            anchor = next_tensordict.get(self.source_key).clone()
        return next_tensordict.set(TEACHER_KEY, anchor)

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._call(tensordict_reset)

    forward = _call

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape, device = observation_spec.shape, observation_spec.device
        observation_spec[TEACHER_KEY] = Bounded(-1, 1, shape=(*shape, 6), device=device)
        return observation_spec


__all__ = [
    "AnchorAction",
    "EXECUTED_KEY",
    "FEATURE_KEY",
    "VISION_ACTION_KEY",
    "ResidualAction",
    "VisionFeatures",
]
