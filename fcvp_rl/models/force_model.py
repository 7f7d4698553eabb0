"""The force dynamics model ``d_psi(o_t, F_t, a_t) -> f_{t+1}`` (paper, Sec. IV-A).

A PointNet++ encoder turns the point cloud ``o_t`` (centred on the gripper point, as the
vision actor sees it) into a latent; an MLP on ``[latent, F_t, a_t]`` (plus, optionally,
the last ``M`` executed actions) predicts the next constrained force ``f_{t+1}`` in
newtons. ``F_t`` is the env's ``force_history``: the last ``N`` wrist-sensor readings
``ee_force``, newest last.

**What the model reads.** By default only the env's policy group: the cloud keys and
``force_history`` (what a real robot senses), never ``force`` itself. The constrained
force ``f_t`` is ``arm_force`` by default, the force on the *body*, which a robot cannot
measure; it is the training target (``("next", "force")`` of a collected dataset), not
an input, so a model trained on sim-B (or real) data is deployable as it is (unless
``constrained_input``, below).

**Target.** ``"absolute"`` (the default, as in the paper) regresses ``f_{t+1}``.
``"delta"`` regresses ``f_{t+1} - f_t`` and adds ``f_t`` back; that needs ``f_t`` as an
input: the wrist force's norm (``force_key="ee_force"``: ``f_t = |force_history[-1]|``)
or, with ``constrained_input``, the constrained force itself.

**Simulator-only input.** ``constrained_input=True`` also feeds ``f_t``, the env's
``force`` now, to the MLP. With the default ``arm_force`` that is the force on the body,
which a robot does not sense: such a model runs in simulation only (the paper's
simulator gives its policy this force). It is the yardstick "persistence" made an
input, so the model can learn the change over the current reading.

**Candidates.** :meth:`~ForceDynamicsModel.encode` runs once per observation;
:meth:`~ForceDynamicsModel.predict` scores ``K`` candidate actions in one batched MLP
call that shares the latent: the first layer's latent/history part is computed once
per observation and only its action part once per candidate.

**Ensembles.** ``ensemble=E`` heads over one shared encoder; ``predict`` returns their
mean and (population) standard deviation, zero for ``E = 1``. The heads are trained on
the same minibatches from different initialisations.

Examples:
    >>> import torch
    >>> model = ForceDynamicsModel(ForceModelConfig(latent=32, hidden=(32,), ensemble=2))
    >>> cloud, cls = torch.rand(2, 40, 3), torch.eye(3)[torch.randint(2, (2, 40))]
    >>> cls[:, -1] = torch.tensor([0.0, 0.0, 1.0])  # the gripper point
    >>> mask = torch.ones(2, 40, dtype=torch.bool)
    >>> latent = model.encode(cloud, cls, mask)
    >>> mean, std = model.predict(latent, torch.zeros(2, 5, 3), torch.rand(2, 64, 6) * 2 - 1)
    >>> latent.shape, mean.shape, bool((std > 0).all())
    (torch.Size([2, 32]), torch.Size([2, 64]), True)
    >>> model.in_keys
    ['pointcloud', 'point_class', 'point_mask', 'force_history']
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor, nn

from fcvp_rl.core.checkpoint import load_checkpoint, load_state
from fcvp_rl.envs.config import as_dataclass
from fcvp_rl.envs.keys import ACTION_DIM, PAST_ACTIONS_KEY
from fcvp_rl.models.nets import PRESETS, PointNet2Encoder
from fcvp_rl.models.policies import CLOUD_KEYS, GRIPPER_CLASS, gripper_centred

PAST_ACTION_CHOICES = (0, 1, 3, 5)
"""The paper's past-action ablation."""

PREDICTION_KEY = "predicted_force"
STD_KEY = "predicted_force_std"


@dataclass(frozen=True)
class ForceModelConfig:
    """How the force dynamics model is built.

    Args:
        preset: PointNet++ width preset of the encoder (``"cpu"`` or ``"paper"``).
        latent: width of the cloud latent.
        history: ``N``, the ``force_history`` rows read (the last ``N``); the env's
            ``history`` must be at least ``N``.
        past_actions: ``M``, the last executed actions fed to the MLP (0, 1, 3 or 5;
            the paper found 0 best).
        ensemble: number of MLP heads ``E`` over the shared encoder.
        hidden: hidden widths of each head.
        target: ``"absolute"`` (regress ``f_{t+1}``, the default, as in the paper: the
            default constrained force, ``arm_force``, is not observable, so a delta
            would have no base to add back) or ``"delta"`` (regress
            ``f_{t+1} - f_t``; only with ``force_key="ee_force"``).
        force_key: the constrained force the model predicts, the env's ``force_key``
            of the training data: ``"arm_force"`` or ``"ee_force"`` (its norm).
        lookahead: ``H``, the steps the prediction covers: the model is trained on the
            maximum force over ``f_{t+1} .. f_{t+H}`` of the same trajectory (1 is the
            paper's next force). Only the targets change, so a filter reads an ``H > 1``
            model as it reads a one-step one: it then keeps the candidates whose predicted
            ``H``-step maximum stays under ``tau``.
        constrained_input: also read ``f_t``, the constrained force now (the env's
            ``force``, :attr:`ForceDynamicsModel.in_keys`' fifth key): simulator-only
            with ``force_key="arm_force"``, which a robot does not sense. Allows
            ``target="delta"`` with any ``force_key``.
        target_clip: train on ``min(target, target_clip)`` (N), and score against it, or
            ``None`` (the force as collected). Above the safety limit every candidate is
            infeasible alike, while a collection without the safety stop holds snags of
            hundreds of newtons whose squared errors would outweigh every step near
            ``tau``; a clip above ``tau`` keeps the ranking where a filter decides.

    Examples:
        >>> ForceModelConfig().target, ForceModelConfig(past_actions=3).past_actions
        ('absolute', 3)
        >>> ForceModelConfig(target="delta")
        Traceback (most recent call last):
        ...
        ValueError: target='delta' needs f_t from the policy view: ...
    """

    preset: str = "cpu"
    latent: int = 128
    history: int = 5
    past_actions: int = 0
    ensemble: int = 1
    hidden: tuple[int, ...] = (256, 256)
    target: str = "absolute"
    force_key: str = "arm_force"
    lookahead: int = 1
    constrained_input: bool = False
    target_clip: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; choose from {sorted(PRESETS)}")
        if self.past_actions not in PAST_ACTION_CHOICES:
            raise ValueError(f"past_actions must be one of {PAST_ACTION_CHOICES}, "
                             f"got {self.past_actions}")  # fmt: skip
        for name in ("latent", "history", "ensemble", "lookahead"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.target_clip is not None and not self.target_clip > 0:
            raise ValueError(f"target_clip must be > 0 N or None, got {self.target_clip}")
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"hidden must be a non-empty list of widths, got {self.hidden}")
        if self.force_key not in ("arm_force", "ee_force"):
            raise ValueError(f"force_key must be 'arm_force' or 'ee_force', got {self.force_key!r}")
        if self.target not in ("absolute", "delta"):
            raise ValueError(f"target must be 'absolute' or 'delta', got {self.target!r}")
        if self.target == "delta" and self.force_key != "ee_force" and not self.constrained_input:
            raise ValueError(
                "target='delta' needs f_t from the policy view: only force_key='ee_force' "
                "(f_t = |force_history[-1]|) has it; arm_force is not sensed by a robot "
                "(constrained_input=true feeds it, simulator-only)"
            )

    @classmethod
    def from_dict(cls, values: Mapping[str, Any] | None) -> ForceModelConfig:
        """From a mapping (a yaml block or a checkpoint's config), rejecting unknown keys."""
        return as_dataclass(cls, values, "force model")

    def to_dict(self) -> dict[str, Any]:
        """Plain data for a checkpoint or a yaml block."""
        out = asdict(self)
        out["hidden"] = list(out["hidden"])
        return out


class EnsembleLinear(nn.Module):
    """``E`` independent linear layers applied to ``(E, R, in)`` inputs with one ``baddbmm``.

    Each member is initialised as ``nn.Linear`` would be (uniform in
    ``+-1/sqrt(fan_in)``); ``fan_in`` may be given larger than ``in_features`` when this
    layer is one part of a linear layer on a concatenation.

    Args:
        ensemble: number of members ``E``.
        in_features: input width.
        out_features: output width.
        bias: add a per-member bias.
        fan_in: the fan-in of the initialisation (default ``in_features``).

    Examples:
        >>> layer = EnsembleLinear(3, 4, 2)
        >>> layer(torch.rand(3, 5, 4)).shape
        torch.Size([3, 5, 2])
    """

    def __init__(
        self, ensemble: int, in_features: int, out_features: int, bias: bool = True,
        fan_in: int | None = None,
    ) -> None:  # fmt: skip
        super().__init__()
        bound = 1 / math.sqrt(fan_in or in_features)
        self.weight = nn.Parameter(torch.empty(ensemble, in_features, out_features))
        nn.init.uniform_(self.weight, -bound, bound)
        self.bias = None
        if bias:
            self.bias = nn.Parameter(torch.empty(ensemble, 1, out_features).uniform_(-bound, bound))

    def forward(self, x: Tensor) -> Tensor:
        """``(E, R, in) -> (E, R, out)``."""
        if self.bias is None:
            return torch.bmm(x, self.weight)
        return torch.baddbmm(self.bias, x, self.weight)


class ForceDynamicsModel(nn.Module):
    """``d(o_t, F_t, a_t) -> f_{t+1}``: PointNet++ latent, force history, action, MLP heads.

    Args:
        config: a :class:`ForceModelConfig` or its fields as a mapping.

    Attributes:
        in_keys: the env keys it reads, in argument order (:meth:`encode`'s cloud, its
            classes and mask, then :meth:`predict`'s ``force_history``): policy-group
            keys only, what ``fcvp_rl.transforms.FCVPTransform`` selects for it; with
            ``constrained_input``, a fifth, ``force`` (:meth:`predict`'s keyword).
        past_actions_key: where :meth:`forward` reads the last ``M`` executed actions
            when ``past_actions > 0`` (not an env key: a dataset's column; an action
            filter passes them to :meth:`predict` itself).
        out_keys: what :meth:`forward` writes: ``predicted_force``, ``predicted_force_std``.
    """

    out_keys = [PREDICTION_KEY, STD_KEY]
    past_actions_key = PAST_ACTIONS_KEY

    def __init__(self, config: ForceModelConfig | Mapping | None = None) -> None:
        super().__init__()
        if not isinstance(config, ForceModelConfig):
            config = ForceModelConfig.from_dict(config)
        self.config = config
        self.in_keys = [*CLOUD_KEYS, "force_history"]
        if config.constrained_input:
            self.in_keys.append("force")
        E, widths = config.ensemble, config.hidden
        self.encoder = PointNet2Encoder(3, config.latent, preset=config.preset)
        context = (config.latent + 3 * config.history + ACTION_DIM * config.past_actions
                   + int(config.constrained_input))  # fmt: skip
        fan_in = context + ACTION_DIM  # the first layer is one linear map of [context, action]
        self.context_layer = EnsembleLinear(E, context, widths[0], fan_in=fan_in)
        self.action_layer = EnsembleLinear(E, ACTION_DIM, widths[0], bias=False, fan_in=fan_in)
        layers: list[nn.Module] = []
        for a, b in zip(widths, (*widths[1:], 1), strict=True):
            layers += [nn.ReLU(), EnsembleLinear(E, a, b)]
        self.head = nn.Sequential(*layers)
        # Set from the training data (set_normalization): inputs and outputs of order 1.
        self.register_buffer("force_scale", torch.ones(()))
        self.register_buffer("target_offset", torch.zeros(()))
        self.register_buffer("target_scale", torch.ones(()))

    def set_normalization(self, force_scale: float, target_offset: float, target_scale: float):
        """Sets the scale of the force history and the offset and scale of the regression
        target (newtons), e.g. their training-set spread and mean; stored in the state."""
        if not (force_scale > 0 and target_scale > 0):
            raise ValueError(f"scales must be positive, got {force_scale}, {target_scale}")
        self.force_scale.fill_(force_scale)
        self.target_offset.fill_(target_offset)
        self.target_scale.fill_(target_scale)

    @property
    def simulator_only(self) -> bool:
        """Whether the model reads a force a robot does not sense (``constrained_input``
        with ``arm_force``): such a model, and a method on it, runs in simulation only."""
        return self.config.constrained_input and self.config.force_key == "arm_force"

    # ------------------------------------------------------------------ inputs

    def _check_cloud(self, pointcloud: Tensor, point_class: Tensor, point_mask: Tensor) -> None:
        if pointcloud.dim() != 3 or pointcloud.shape[-1] != 3:
            raise ValueError(f"pointcloud must be (B, Np, 3), got {tuple(pointcloud.shape)}")
        if point_class.shape != pointcloud.shape or point_mask.shape != pointcloud.shape[:2]:
            raise ValueError(
                f"point_class must be (B, Np, 3) and point_mask (B, Np) like pointcloud "
                f"{tuple(pointcloud.shape)}, got {tuple(point_class.shape)} and "
                f"{tuple(point_mask.shape)}"
            )
        if point_mask.dtype != torch.bool:
            raise ValueError(f"point_mask must be bool, got {point_mask.dtype}")
        grip = (point_class[..., GRIPPER_CLASS] > 0) & point_mask
        if not bool(grip.any(-1).all()):
            bad = torch.nonzero(~grip.any(-1)).flatten().tolist()
            raise ValueError(f"cloud(s) {bad} have no gripper point (point_class column 2)")

    def _centred(self, pointcloud: Tensor, point_class: Tensor, point_mask: Tensor) -> Tensor:
        self._check_cloud(pointcloud, point_class, point_mask)
        return gripper_centred(pointcloud, point_class, point_mask)[0]

    def geometry(self, pointcloud: Tensor, point_class: Tensor, point_mask: Tensor) -> TensorDict:
        """The encoder's sampling and neighbour indices of the gripper-centred clouds.

        They depend only on the cloud, so a trainer computes them once per transition and
        :meth:`encode` then skips them (same output).

        Args:
            pointcloud: ``(B, Np, 3)``; point_class: ``(B, Np, 3)``; point_mask: ``(B, Np)``.

        Returns:
            :meth:`fcvp_rl.models.nets.PointNet2Encoder.geometry`, batch ``[B]``.
        """
        xyz = self._centred(pointcloud, point_class, point_mask)
        return self.encoder.geometry(xyz, point_mask)

    def encode(
        self,
        pointcloud: Tensor,
        point_class: Tensor,
        point_mask: Tensor,
        geometry: TensorDictBase | None = None,
    ) -> Tensor:
        """The latent of each observation's cloud, centred on its gripper point.

        Args:
            pointcloud: ``(B, Np, 3)`` world-frame points, metres.
            point_class: ``(B, Np, 3)`` one-hot garment / arm / gripper.
            point_mask: ``(B, Np)`` bool, True for real points.
            geometry: :meth:`geometry` of these clouds, or None to compute it.

        Returns:
            ``(B, latent)``.

        Raises:
            ValueError: for wrong shapes, a non-bool mask or a cloud without a gripper point.
        """
        xyz = self._centred(pointcloud, point_class, point_mask)
        return self.encoder(xyz, point_class, point_mask, geometry=geometry)

    def current_force(self, force_history: Tensor, force: Tensor | None) -> Tensor:
        """``f_t`` ``(B,)`` that a ``delta`` target adds back: ``force`` with
        ``constrained_input``, else the newest wrist reading's norm."""
        if not self.config.constrained_input:
            return force_history[:, -1].norm(dim=-1)
        B = force_history.shape[0]
        if force is None or force.shape not in ((B,), (B, 1)):
            shape = None if force is None else tuple(force.shape)
            raise ValueError(f"this model reads the constrained force now: force must be "
                             f"(B={B}, 1), got {shape}")  # fmt: skip
        return force.reshape(B)

    def _context(
        self, latent: Tensor, force_history: Tensor, past_actions: Tensor | None,
        now: Tensor | None,
    ) -> Tensor:  # fmt: skip
        """The MLP's per-observation input; ``now``: :meth:`current_force`, read with
        ``constrained_input``."""
        B, cfg = latent.shape[0], self.config
        if latent.shape != (B, cfg.latent):
            raise ValueError(f"latent must be (B, {cfg.latent}), got {tuple(latent.shape)}")
        shape = tuple(force_history.shape)
        if len(shape) != 3 or shape[0] != B or shape[1] < cfg.history or shape[2] != 3:
            raise ValueError(f"force_history must be (B={B}, >= {cfg.history}, 3) (the last "
                             f"{cfg.history} rows are read), got {shape}")  # fmt: skip
        history = force_history[:, -cfg.history :]
        parts = [latent, (history / self.force_scale).flatten(1)]
        M = cfg.past_actions
        if M:
            shape = None if past_actions is None else tuple(past_actions.shape)
            if shape is None or len(shape) != 3 or shape[0] != B or shape[1] < M or shape[2] != 6:
                raise ValueError(
                    f"this model reads the last {M} past actions: past_actions must be "
                    f"(B={B}, >= {M}, 6), newest last, got {shape}"
                )
            parts.append(past_actions[:, -M:].flatten(1))
        if cfg.constrained_input:
            parts.append(now.unsqueeze(-1) / self.force_scale)
        return torch.cat(parts, -1)

    # ------------------------------------------------------------------ prediction

    def members(
        self,
        latent: Tensor,
        force_history: Tensor,
        actions: Tensor,
        past_actions: Tensor | None = None,
        force: Tensor | None = None,
    ) -> Tensor:
        """Every head's predicted next force for every candidate: ``(E, B, K)``, newtons.

        Args:
            latent: ``(B, latent)`` from :meth:`encode`.
            force_history: ``(B, >= N, 3)`` the last ``ee_force`` readings, newest last
                (the last ``N`` are read).
            actions: ``(B, K, 6)`` candidate actions in ``[-1, 1]``.
            past_actions: ``(B, >= M, 6)`` the last executed actions, newest last (the
                last ``M`` are read); needed when ``past_actions > 0``, else ignored.
            force: ``(B, 1)`` the constrained force now; needed with
                ``constrained_input``, else ignored.

        Returns:
            ``(E, B, K)`` predictions of ``f_{t+1}``.
        """
        cfg = self.config
        uses_now = cfg.constrained_input or cfg.target == "delta"
        now = self.current_force(force_history, force) if uses_now else None
        context = self._context(latent, force_history, past_actions, now)
        B, E = latent.shape[0], cfg.ensemble
        if actions.dim() != 3 or actions.shape[0] != B or actions.shape[2] != ACTION_DIM:
            raise ValueError(f"actions must be (B={B}, K, 6), got {tuple(actions.shape)}")
        if not bool(torch.isfinite(actions).all()):
            raise ValueError("actions hold NaN or inf")
        K = actions.shape[1]
        # [context, a] @ W = context @ W_c (once per observation) + a @ W_a (per candidate)
        per_obs = self.context_layer(context.expand(E, B, -1))  # (E, B, H)
        per_action = self.action_layer(actions.reshape(1, B * K, ACTION_DIM).expand(E, -1, -1))
        h = per_obs.unsqueeze(2) + per_action.view(E, B, K, -1)
        out = self.head(h.view(E, B * K, -1)).view(E, B, K)
        out = self.target_offset + self.target_scale * out
        if cfg.target == "delta":
            out = out + now.unsqueeze(-1)
        return out

    def predict(
        self,
        latent: Tensor,
        force_history: Tensor,
        actions: Tensor,
        past_actions: Tensor | None = None,
        force: Tensor | None = None,
    ) -> tuple[Tensor, Tensor]:
        """The predicted next force for each of ``K`` candidate actions.

        Args:
            latent: ``(B, latent)`` from :meth:`encode` (one per observation, shared by
                its candidates).
            force_history: ``(B, >= N, 3)`` the last ``ee_force`` readings, newest last
                (the last ``N`` are read).
            actions: ``(B, K, 6)`` candidate actions in ``[-1, 1]``.
            past_actions: ``(B, >= M, 6)`` the last executed actions, newest last; needed
                when the model's ``past_actions`` is not 0, else ignored.
            force: ``(B, 1)`` the constrained force now (the env's ``force``); needed
                with ``constrained_input``, else ignored.

        Returns:
            ``mean (B, K)``: the predicted ``f_{t+1}``, newtons (the heads' mean);
            ``std (B, K)``: the heads' standard deviation (zero for one head).

        Raises:
            ValueError: for wrong shapes, missing past actions or non-finite actions.
        """
        out = self.members(latent, force_history, actions, past_actions, force)
        return out.mean(0), out.std(0, correction=0)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Writes the predicted next force of ``tensordict["action"]``, TensorDictModule-style.

        Reads :attr:`in_keys`, ``action`` and (``past_actions > 0``)
        :attr:`past_actions_key`. ``action``: ``(*B, 6)`` (one action per observation:
        writes ``predicted_force`` and ``predicted_force_std`` ``(*B, 1)``) or
        ``(*B, K, 6)`` (``K`` candidates: ``(*B, K)``).

        Args:
            tensordict: observations with batch size ``*B``.

        Returns:
            ``tensordict``, with :attr:`out_keys` set.
        """
        batch = tensordict.batch_size
        flat = tensordict.reshape(-1)
        action = flat.get("action")
        if action.dim() == 2:  # one action per observation
            action = action.unsqueeze(1)
        latent = self.encode(flat["pointcloud"], flat["point_class"], flat["point_mask"])
        past = flat.get(self.past_actions_key) if self.config.past_actions else None
        force = flat.get("force") if self.config.constrained_input else None
        mean, std = self.predict(latent, flat["force_history"], action, past, force)
        tensordict.set(PREDICTION_KEY, mean.reshape(*batch, -1))
        tensordict.set(STD_KEY, std.reshape(*batch, -1))
        return tensordict


def load_force_model(path: str | Path, device: str | torch.device = "cpu") -> ForceDynamicsModel:
    """The force dynamics model stored in a ``force_model`` checkpoint, in eval mode.

    Args:
        path: a checkpoint written by :func:`fcvp_rl.algos.force_regression.train_force_model`
            (``force_model.pt``, ``best.pt`` or ``last.pt``).
        device: where the model goes.

    Raises:
        fcvp_rl.core.checkpoint.CheckpointError: a missing, unreadable or mismatched checkpoint.
    """
    payload = load_checkpoint(path, "force_model", map_location=device)
    model = ForceDynamicsModel(ForceModelConfig.from_dict(payload["config"]["model"]))
    load_state(model, payload["state"]["model"], path)
    return model.to(device).eval()


__all__ = [
    "PREDICTION_KEY",
    "STD_KEY",
    "EnsembleLinear",
    "ForceDynamicsModel",
    "ForceModelConfig",
    "load_force_model",
]
