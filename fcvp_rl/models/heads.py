"""Policy and critic heads on the frozen vision feature and the wrist force.

The baselines trained in sim B (Multimodal, Force Residual, Multimodal Safe RL) start
from the shipped vision policy ``pi_v`` and learn small heads over what
:class:`~fcvp_rl.transforms.vision.VisionFeatures` writes: ``pi_v``'s gripper-point
feature (``actor_feature``) and mode action (``vision_action``), beside the sensed
``force_history``. Two kinds:

- ``"multimodal"``: a ``TanhNormal`` actor on ``[feature, force history]``. Its output
  is ``pi_v``'s own output layer (a trainable copy) plus a force branch whose last layer
  starts at zero, so before any update it acts exactly as ``pi_v`` (the pretrained
  vision policy of the paper's Multimodal baseline) and learns how force should change
  the action.
- ``"residual"``: a ``TanhNormal`` over a residual ``delta`` on ``[feature, force
  history, vision action]``, its mean starting at zero; the env executes
  ``clip(vision_action + scale * delta)``
  (:class:`~fcvp_rl.transforms.vision.ResidualAction`).

Critics (:func:`make_head_critic`) are MLPs on the same inputs and the action; the cost
critic of SAC-Lagrangian is one writing ``state_action_cost_value``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator

from fcvp_rl.core.checkpoint import CheckpointError, load_checkpoint, load_state
from fcvp_rl.envs.config import as_dataclass
from fcvp_rl.envs.keys import ACTION_DIM
from fcvp_rl.models.policies import FEATURE_KEY, VISION_ACTION_KEY, GripperPointNet

KINDS = ("multimodal", "residual")


@dataclass(frozen=True)
class HeadConfig:
    """How a head over the vision feature and the force is built.

    Args:
        kind: ``"multimodal"`` or ``"residual"`` (see the module docstring).
        feature_dim: width of ``actor_feature`` (the vision actor's; set by the trainer).
        history: ``force_history`` length N (the env's).
        hidden: hidden widths of the force branch, the residual MLP and the critics.
        force_scale: N; forces are divided by it before the MLPs (about ``tau``).
        init_scale: the action scale at a zero output (before the tanh); a multimodal
            head takes the vision policy's, so it starts as ``pi_v``.
        min_scale: floor of the action scale (likewise).
    """

    kind: str = "multimodal"
    feature_dim: int = 0
    history: int = 5
    hidden: tuple[int, ...] = (256, 256)
    force_scale: float = 5.0
    init_scale: float = 0.1
    min_scale: float = 0.01

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any] | None) -> HeadConfig:
        """From a mapping (a yaml block), rejecting unknown keys."""
        return as_dataclass(cls, values, "head")

    def to_dict(self) -> dict[str, Any]:
        """Plain data for a checkpoint's config."""
        return {**asdict(self), "hidden": list(self.hidden)}

    @property
    def in_keys(self) -> list[str]:
        """What the head reads, in argument order."""
        keys = [FEATURE_KEY, "force_history"]
        return [*keys, VISION_ACTION_KEY] if self.kind == "residual" else keys

    @property
    def in_width(self) -> int:
        return self.feature_dim + 3 * self.history + (ACTION_DIM if self.kind == "residual" else 0)


def _inputs(config: HeadConfig, feature, force_history, *rest) -> torch.Tensor:
    force = force_history.flatten(-2) / config.force_scale
    return torch.cat([feature, force, *rest], -1)


def _softplus_inverse(x: float) -> float:
    return float(torch.log(torch.expm1(torch.tensor(x))))


class ForceHead(nn.Module):
    """``loc`` and ``scale`` of the action (or of the residual) from the head's inputs.

    Args:
        config: the :class:`HeadConfig` (``feature_dim`` set).
        vision: the vision actor's net; a ``"multimodal"`` head starts from a copy of
            its output layer (pass ``None`` when a checkpoint brings the weights).
    """

    def __init__(self, config: HeadConfig, vision: GripperPointNet | None = None) -> None:
        super().__init__()
        if config.feature_dim <= 0:
            raise ValueError("HeadConfig.feature_dim must be set (the vision feature's width)")
        self.config = config
        self.mlp = MLP(in_features=config.in_width, out_features=2 * ACTION_DIM,
                       num_cells=list(config.hidden))  # fmt: skip
        last = self.mlp[-1]
        nn.init.zeros_(last.weight)  # starts as pi_v (multimodal) or as a zero residual
        nn.init.zeros_(last.bias)
        self.vision = None
        if config.kind == "multimodal":
            self.vision = nn.Linear(config.feature_dim, 2 * ACTION_DIM)
            if vision is not None:
                self.vision.load_state_dict(vision.net.head.state_dict())
        # the same offset as the vision net's: softplus(bias) + floor = init_scale at zero
        self.bias = _softplus_inverse(config.init_scale - config.min_scale)

    def forward(self, feature, force_history, *rest) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.mlp(_inputs(self.config, feature, force_history, *rest))
        if self.vision is not None:
            out = out + self.vision(feature)
        loc, raw = out.split(ACTION_DIM, dim=-1)
        return loc, nn.functional.softplus(raw + self.bias) + self.config.min_scale


def make_head_actor(
    config: HeadConfig, vision: GripperPointNet | None = None
) -> ProbabilisticActor:
    """A ``TanhNormal`` actor over ``[-1, 1]^6`` on the head's inputs."""
    module = TensorDictModule(ForceHead(config, vision), in_keys=config.in_keys,
                              out_keys=["loc", "scale"])  # fmt: skip
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
        default_interaction_type="random",
    )


class _HeadCritic(nn.Module):
    def __init__(self, config: HeadConfig) -> None:
        super().__init__()
        self.config = config
        self.mlp = MLP(in_features=config.in_width + ACTION_DIM, out_features=1,
                       num_cells=list(config.hidden))  # fmt: skip

    def forward(self, feature, force_history, *rest):
        return self.mlp(_inputs(self.config, feature, force_history, *rest))


def make_head_critic(config: HeadConfig, out_key: str = "state_action_value") -> ValueOperator:
    """A Q-network on the head's inputs and ``action`` (``out_key``: a cost critic's own)."""
    return ValueOperator(_HeadCritic(config), in_keys=[*config.in_keys, "action"],
                         out_keys=[out_key])  # fmt: skip


def load_head_actor(
    path: str | Path, device: str = "cpu", residual_scale: float | None = None
) -> ProbabilisticActor:
    """The head actor stored in a checkpoint that ``fcvp-rl train`` wrote for a sim-B
    baseline (:func:`fcvp_rl.algos.sac.train_sac`'s; ``config["policy"]["head"]`` holds
    the :class:`HeadConfig`).

    Args:
        path: the checkpoint.
        device: where the actor goes.
        residual_scale: the reach the caller executes the head's residual at (``None``:
            the head's action is executed as it is). A residual learned at one reach
            means other actions at any other, so a checkpoint that records another is
            refused (heads trained before the reach was recorded are not checked).

    Raises:
        fcvp_rl.core.checkpoint.CheckpointError: missing, unreadable or mismatched checkpoint.
        ValueError: the checkpoint was trained at another ``residual_scale``.
    """
    payload = load_checkpoint(path, ("sac",), map_location=device)
    policy = payload["config"].get("policy", {})
    head = policy.get("head")
    if head is None:
        raise CheckpointError(f"{path} holds no head config: not a sim-B baseline's checkpoint")
    trained = policy.get("residual_scale", residual_scale)
    if trained != residual_scale:
        raise ValueError(f"{path} was trained with residual_scale={trained}, the policy acting "
                         f"with it has {residual_scale}: set residual_scale={trained}")  # fmt: skip
    actor = make_head_actor(HeadConfig.from_dict(head))
    load_state(actor, payload["state"]["actor"], path)
    return actor.to(device).eval()


__all__ = [
    "HeadConfig",
    "ForceHead",
    "load_head_actor",
    "make_head_actor",
    "make_head_critic",
]
