"""The vision policy and its critics: PointNet++ modules on the env's policy view.

- **Actor**: a segmentation PointNet++ over the cloud (garment, arm, gripper point), its
  output read at the gripper point: ``loc`` and ``scale`` of a ``TanhNormal`` over the
  6D action (as in Wang et al., RSS 2023, and the paper). The cloud is centred on the
  gripper, so the net sees the scene from the hand.
- **Critics**: twin Q-networks. ``"latent"`` (default) encodes the cloud once with a
  PointNet++ encoder and attaches the action to the latent; ``"pointwise"`` repeats the
  action on every point as the prior work does (several times dearer: ``bench/nets.py``);
  ``"privileged"`` is an MLP on simulator ground truth, for asymmetric actor-critic in
  sim A only (never for anything trained in sim B).

Every module reads only keys of the env's policy group, except the privileged critic.
:func:`load_policy` rebuilds an actor from any checkpoint a trainer wrote.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator

from fcvp_rl.core.checkpoint import load_checkpoint, load_state
from fcvp_rl.envs.config import as_dataclass
from fcvp_rl.envs.keys import ACTION_DIM, POLICY_KEYS
from fcvp_rl.models.nets import PointNet2Encoder, PointNet2Seg, compact

CLOUD_KEYS = ("pointcloud", "point_class", "point_mask")
GRIPPER_CLASS = 2  # point_class column of the gripper point
GEOMETRY_KEY = "geometry"  # a transition's PointNet++ geometry, as a replay buffer stores it
FEATURE_KEY = "actor_feature"  # the vision actor's gripper-point feature, as a head reads it
VISION_ACTION_KEY = "vision_action"  # the vision actor's mode action, beside a head's


@dataclass(frozen=True)
class PolicyConfig:
    """How the actor and critics are built.

    Args:
        preset: PointNet++ width preset (``"cpu"`` narrow, ``"paper"`` the prior work's).
        min_scale: floor of the action scale (before the tanh), so the log-probability
            of any action stays finite.
        init_scale: the scale an untrained actor starts near.
        critic: ``"latent"``, ``"pointwise"`` or ``"privileged"`` (sim A only).
        critic_latent: width of the critic's cloud latent.
        critic_hidden: hidden widths of the critic MLP.
    """

    preset: str = "cpu"
    min_scale: float = 0.01
    init_scale: float = 0.3
    critic: str = "latent"
    critic_latent: int = 256
    critic_hidden: tuple[int, ...] = (256, 256)

    def __post_init__(self) -> None:
        if self.critic not in ("latent", "pointwise", "privileged"):
            raise ValueError(
                f"critic must be 'latent', 'pointwise' or 'privileged', got {self.critic!r}"
            )
        object.__setattr__(self, "critic_hidden", tuple(self.critic_hidden))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any] | None) -> PolicyConfig:
        """From a mapping (a yaml block), rejecting unknown keys."""
        return as_dataclass(cls, values, "policy")


def _flat(x: torch.Tensor, tail: int) -> tuple[torch.Tensor, torch.Size]:
    """``x`` with its leading (batch, time, ...) dims flattened into one."""
    lead = x.shape[: x.dim() - tail]
    return x.reshape(-1, *x.shape[x.dim() - tail :]), lead


def gripper_centred(cloud: torch.Tensor, point_class: torch.Tensor, mask: torch.Tensor):
    """The cloud relative to its gripper point, and that point's index ``(B, 1)``."""
    index = (point_class[..., GRIPPER_CLASS] * mask).argmax(-1, keepdim=True)
    grip = cloud.gather(1, index.unsqueeze(-1).expand(-1, -1, 3))
    return torch.where(mask.unsqueeze(-1), cloud - grip, torch.zeros_like(cloud)), index


class GripperPointNet(nn.Module):
    """Per-point PointNet++ outputs read at the gripper point: ``loc``, ``scale``.

    Args:
        config: the :class:`PolicyConfig`.
    """

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.config = config
        self.net = PointNet2Seg(3, 2 * ACTION_DIM, preset=config.preset)
        # softplus(bias) + min_scale = init_scale at a zero output
        target = config.init_scale - config.min_scale
        self.scale_bias = float(torch.log(torch.expm1(torch.tensor(target))))

    def features(
        self,
        cloud: torch.Tensor,
        point_class: torch.Tensor,
        mask: torch.Tensor,
        geometry: TensorDictBase | None = None,
    ) -> torch.Tensor:
        """The net's feature at the gripper point ``(*B, F)``, before its output layer;
        ``geometry`` (:func:`cloud_geometry`'s) skips the sampling and grouping."""
        (cloud, lead), (point_class, _), (mask, _) = (
            _flat(cloud, 2), _flat(point_class, 2), _flat(mask, 1)
        )  # fmt: skip
        xyz, index = gripper_centred(cloud, point_class, mask)
        feature = self.net.features_at(xyz, point_class, mask, geometry, query=index).squeeze(1)
        return feature.reshape(*lead, -1)

    def geometry(
        self, cloud: torch.Tensor, point_class: torch.Tensor, mask: torch.Tensor
    ) -> TensorDict:
        """The seg net's geometry of the gripper-centred clouds, indices as int16: what
        :meth:`features` and the critics of the same preset read (same outputs)."""
        (cloud, lead), (point_class, _), (mask, _) = (
            _flat(cloud, 2), _flat(point_class, 2), _flat(mask, 1)
        )  # fmt: skip
        xyz, _ = gripper_centred(cloud, point_class, mask)
        return compact(self.net.geometry(xyz, mask)).reshape(lead)

    def action_params(self, feature: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``loc`` and ``scale`` of the action from a gripper-point feature."""
        return _action_params(self.net.head, feature, self.scale_bias, self.config.min_scale)

    def forward(
        self,
        cloud: torch.Tensor,
        point_class: torch.Tensor,
        mask: torch.Tensor,
        geometry: TensorDictBase | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        return self.action_params(self.features(cloud, point_class, mask, geometry))


def _action_params(head: nn.Linear, feature: torch.Tensor, bias: float, floor: float):
    loc, raw = head(feature).split(ACTION_DIM, dim=-1)
    return loc, nn.functional.softplus(raw + bias) + floor


class _GripperFeature(nn.Module):
    """A vision actor's net up to the gripper-point feature. The net is referenced, not
    registered, so the actor's output layer (shared with :class:`_ActionHead`) is never
    among this module's parameters: frozen (``trunk=False``) it has none; with ``trunk``
    it registers the layers below the output layer, which a shared-encoder SAC trains
    with the critics' loss."""

    def __init__(self, net: GripperPointNet, trunk: bool = False) -> None:
        super().__init__()
        object.__setattr__(self, "_net", net)
        if trunk:
            self.trunk = nn.ModuleList([net.net.sa, net.net.global_sa, net.net.fp])

    def forward(self, cloud, point_class, mask, geometry=None):
        return self._net.features(cloud, point_class, mask, geometry)


class _Geometry(nn.Module):
    """:meth:`GripperPointNet.geometry` as a module (no parameters)."""

    def __init__(self, net: GripperPointNet) -> None:
        super().__init__()
        object.__setattr__(self, "_net", net)

    def forward(self, cloud, point_class, mask):
        return self._net.geometry(cloud, point_class, mask)


class _ActionHead(nn.Module):
    """A vision actor's output layer (shared, not copied) on its gripper-point feature."""

    def __init__(self, net: GripperPointNet) -> None:
        super().__init__()
        self.linear = net.net.head
        self.bias, self.floor = net.scale_bias, net.config.min_scale

    def forward(self, feature):
        return _action_params(self.linear, feature, self.bias, self.floor)


def _actor(module: TensorDictModuleBase) -> ProbabilisticActor:
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
        default_interaction_type="random",
    )


def _cloud_keys(geometry: bool) -> list[str]:
    return [*CLOUD_KEYS, GEOMETRY_KEY] if geometry else list(CLOUD_KEYS)


def make_actor(config: PolicyConfig | Mapping | None = None) -> ProbabilisticActor:
    """The vision actor: ``TanhNormal`` over ``[-1, 1]^6`` from the gripper point's output.

    Reads ``pointcloud``, ``point_class``, ``point_mask``; writes ``loc``, ``scale``,
    ``action`` and ``action_log_prob``. Its mode is the deterministic action.
    """
    config = config if isinstance(config, PolicyConfig) else PolicyConfig.from_dict(config)
    net = TensorDictModule(GripperPointNet(config), in_keys=list(CLOUD_KEYS),
                           out_keys=["loc", "scale"])  # fmt: skip
    return _actor(net)


def vision_net(actor: ProbabilisticActor) -> GripperPointNet:
    """The :class:`GripperPointNet` of a vision actor (:func:`make_actor`'s)."""
    return actor.module[0].module


def cloud_geometry(actor: ProbabilisticActor) -> TensorDictModule:
    """Writes ``geometry``, the PointNet++ sampling and grouping indices of the
    gripper-centred cloud (int16), for a replay buffer to store with each transition:
    :func:`with_geometry`'s actor and the critics of :func:`make_critic` (``geometry=True``,
    same preset) then skip computing them, with the same outputs.

    Examples:
        >>> import torch
        >>> from fcvp_rl.envs import DressingEnv
        >>> td = DressingEnv(num_envs=2, settle_steps=1).reset()
        >>> actor = make_actor()
        >>> td = cloud_geometry(actor)(td)
        >>> td["geometry", "sa0", "neighbours"].dtype, td["geometry"].batch_size
        (torch.int16, torch.Size([2]))
        >>> fast = with_geometry(actor)
        >>> torch.equal(fast(td.clone())["loc"], actor(td.clone())["loc"])
        True
    """
    return TensorDictModule(_Geometry(vision_net(actor)), in_keys=list(CLOUD_KEYS),
                            out_keys=[GEOMETRY_KEY])  # fmt: skip


def with_geometry(actor: ProbabilisticActor) -> ProbabilisticActor:
    """The same actor (its parameters shared) reading a stored ``geometry`` as well:
    what a trainer's loss runs on a replay buffer filled through :func:`cloud_geometry`."""
    net = TensorDictModule(vision_net(actor), in_keys=_cloud_keys(True), out_keys=["loc", "scale"])
    return _actor(net)


def frozen_heads(
    actor: ProbabilisticActor,
    config: PolicyConfig | Mapping | None = None,
    *,
    shared: bool = False,
    geometry: bool = False,
) -> tuple[TensorDictModule, ProbabilisticActor, ValueOperator]:
    """The split of a vision actor into an encoder and heads on its gripper-point
    feature: frozen, for cheap fine-tuning on a CPU, or ``shared`` for end-to-end SAC.

    Args:
        actor: a :func:`make_actor` actor; the modules returned share its weights.
        config: the critic's widths (``critic_hidden``).
        shared: the encoder registers the layers below the actor's output layer (for
            :class:`~fcvp_rl.algos.sac.SharedEncoderSACLoss`, which trains them with
            the critics' loss); otherwise it has no parameters (frozen).
        geometry: the encoder reads a stored ``geometry`` (:func:`cloud_geometry`).

    Returns:
        ``encoder`` (the actor's PointNet++ up to the gripper-point feature, written as
        ``actor_feature``; frozen, SAC runs it once per collected transition), ``head``
        (the actor's output layer on ``actor_feature``: a ``ProbabilisticActor`` that
        shares its weights with ``actor``, so training it trains ``actor``) and a
        critic on ``actor_feature`` and ``action``.
    """
    config = config if isinstance(config, PolicyConfig) else PolicyConfig.from_dict(config)
    net = vision_net(actor)
    encoder = TensorDictModule(_GripperFeature(net, trunk=shared), in_keys=_cloud_keys(geometry),
                               out_keys=["actor_feature"])  # fmt: skip
    head = _actor(
        TensorDictModule(_ActionHead(net), in_keys=["actor_feature"], out_keys=["loc", "scale"])
    )
    mlp = MLP(in_features=net.net.feature_dim + ACTION_DIM, out_features=1,
              num_cells=list(config.critic_hidden))  # fmt: skip
    return encoder, head, ValueOperator(mlp, in_keys=["actor_feature", "action"])


class LatentCritic(nn.Module):
    """Q(o, a): a PointNet++ latent of the cloud with the action attached, then an MLP."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.encoder = PointNet2Encoder(3, config.critic_latent, preset=config.preset)
        self.head = MLP(
            in_features=config.critic_latent + ACTION_DIM,
            out_features=1,
            num_cells=list(config.critic_hidden),
        )

    def forward(self, cloud, point_class, mask, action, geometry=None):
        (cloud, lead), (point_class, _), (mask, _), (action, _) = (
            _flat(cloud, 2), _flat(point_class, 2), _flat(mask, 1), _flat(action, 1)
        )  # fmt: skip
        xyz, _ = gripper_centred(cloud, point_class, mask)
        latent = self.encoder(xyz, point_class, mask, geometry)
        return self.head(torch.cat([latent, action], -1)).reshape(*lead, 1)


class PointwiseCritic(nn.Module):
    """Q(o, a) with the action repeated on every point (the prior work's critic)."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.encoder = PointNet2Encoder(3 + ACTION_DIM, config.critic_latent, config.preset)
        self.head = MLP(
            in_features=config.critic_latent, out_features=1, num_cells=list(config.critic_hidden)
        )

    def forward(self, cloud, point_class, mask, action, geometry=None):
        (cloud, lead), (point_class, _), (mask, _), (action, _) = (
            _flat(cloud, 2), _flat(point_class, 2), _flat(mask, 1), _flat(action, 1)
        )  # fmt: skip
        xyz, _ = gripper_centred(cloud, point_class, mask)
        per_point = action.unsqueeze(1).expand(-1, xyz.shape[1], -1)
        features = torch.cat([point_class, per_point], -1)
        latent = self.encoder(xyz, features, mask, geometry)
        return self.head(latent).reshape(*lead, 1)


PRIVILEGED_STATE = ("arm_polyline", "armhole_center", "armhole_normal", "gripper_pos")


class PrivilegedCritic(nn.Module):
    """Q(s, a) on simulator ground truth (arm polyline, armhole frame, gripper): sim A only."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        width = 12 + 3 + 3 + 3 + ACTION_DIM
        self.head = MLP(in_features=width, out_features=1, num_cells=list(config.critic_hidden))

    def forward(self, polyline, centre, normal, gripper, action):
        grip = gripper.unsqueeze(-2)
        rel = torch.cat([(polyline - grip).flatten(-2), centre - gripper, normal], -1)
        return self.head(torch.cat([rel, gripper, action], -1))


def make_critic(
    config: PolicyConfig | Mapping | None = None, geometry: bool = False
) -> ValueOperator:
    """One Q-network (``SACLoss`` makes the twin); writes ``state_action_value``; with
    ``geometry``, a cloud critic reads a stored ``geometry`` too (:func:`cloud_geometry`)."""
    config = config if isinstance(config, PolicyConfig) else PolicyConfig.from_dict(config)
    if config.critic == "privileged":
        return ValueOperator(PrivilegedCritic(config), in_keys=[*PRIVILEGED_STATE, "action"])
    cls = LatentCritic if config.critic == "latent" else PointwiseCritic
    keys = [*CLOUD_KEYS, "action"] + ([GEOMETRY_KEY] if geometry else [])
    return ValueOperator(cls(config), in_keys=keys)


def read_keys(module: TensorDictModuleBase) -> set[str]:
    """The env keys a module reads: its ``in_keys``, less the actor's own intermediates."""
    keys = {k if isinstance(k, str) else k[-1] for k in module.in_keys}
    if isinstance(module, ProbabilisticActor):
        keys = {k for m in module.module for k in m.in_keys}
    return keys - {"loc", "scale"}


def check_policy_inputs(module: TensorDictModuleBase) -> TensorDictModuleBase:
    """Raises unless ``module`` reads only the policy group (and ``action``): what a
    deployed actor, and anything trained in sim B, may see."""
    leaked = read_keys(module) - set(POLICY_KEYS) - {"action"}
    if leaked:
        raise ValueError(f"reads keys outside the policy group: {sorted(leaked)}")
    return module


def policy_config_dict(config: PolicyConfig) -> dict[str, Any]:
    """Plain data for a checkpoint's ``config["policy"]``."""
    out = asdict(config)
    out["critic_hidden"] = list(out["critic_hidden"])
    return out


def load_policy(path: str | Path, device: str = "cpu") -> ProbabilisticActor:
    """The actor stored in a checkpoint written by any trainer (``dagger``, ``sac``, ...).

    Raises:
        fcvp_rl.core.checkpoint.CheckpointError: missing, unreadable or mismatched checkpoint.
    """
    payload = load_checkpoint(path, ("dagger", "sac", "policy"), map_location=device)
    actor = make_actor(payload["config"]["policy"])
    load_state(actor, payload["state"]["actor"], path)
    return actor.to(device).eval()


__all__ = [
    "PolicyConfig",
    "check_policy_inputs",
    "cloud_geometry",
    "load_policy",
    "make_actor",
    "make_critic",
    "with_geometry",
]
