"""Soft Actor-Critic from TorchRL parts, generic over the actor and critic modules.

The loop, top to bottom in :func:`train_sac`: a single-process ``Collector`` steps the
batched env (or, with ``collector_workers`` > 1, TorchRL's ``MultiSyncCollector`` over
worker processes that each step a share of the slots; uniform random actions for the
first ``init_random_frames``), each batch
is flattened, optionally passed through a frozen ``encoder``, cut down to the keys the
heads read and written to a ``TensorDictReplayBuffer``; then ``updates_per_batch``
gradient steps of ``SACLoss`` (two Q nets, TD(0) targets, learned temperature) with
``SoftUpdate`` target nets, an optional behaviour-cloning term toward a
``"teacher_action"`` key, periodic evaluation (``best.pt``) and checkpoints
(``last.pt`` plus the replay buffer, which ``resume=True`` continues from).

Frozen-encoder mode: the actor and critic are small heads over latents an ``encoder``
(e.g. a PointNet++) writes. The encoder runs once per collected transition, under
``torch.no_grad()``, and the buffer stores its outputs, so no update recomputes it. The
same hook stores what an update would otherwise recompute, e.g. the PointNet++ geometry
(:func:`fcvp_rl.models.policies.cloud_geometry`).

Shared-encoder mode (``shared_encoder``, :class:`SharedEncoderSACLoss`): the actor and
the twin critics are heads over one trained encoder's output, as in DrQ (Kostrikov et
al., 2020) and SAC-AE (Yarats et al., 2019); one encoder pass on ``o`` and one on ``o'``
per update instead of one per network and input.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector, MultiAsyncCollector, MultiSyncCollector
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.utils import CloudpickleWrapper
from torchrl.envs import EnvBase
from torchrl.modules import ProbabilisticActor
from torchrl.objectives import SACLoss, SoftUpdate
from torchrl.record.loggers import get_logger
from tqdm import tqdm

from fcvp_rl.algos.sac_lagrangian import SACLagrangianLoss, discounted_cost_limit
from fcvp_rl.algos.teacher import BC_LOSSES, TEACHER_KEY
from fcvp_rl.core.checkpoint import (
    CheckpointError,
    git_commit,
    load_checkpoint,
    load_state,
    save_checkpoint,
)
from fcvp_rl.core.stats import interval


@dataclass(frozen=True)
class SACConfig:
    """SAC hyperparameters; plain types only, so a hydra yaml maps onto it.

    Attributes:
        total_frames: env frames to collect in all (a resumed run counts its past frames).
        frames_per_batch: frames per collector batch, a multiple of the env's batch size.
        init_random_frames: frames of uniform random actions before the policy acts;
            no update happens before this many frames are in the buffer.
        batch_size: transitions per gradient update.
        updates_per_batch: gradient updates after each collected batch (the
            update-to-data ratio is ``updates_per_batch / frames_per_batch``).
        critic_warmup: updates that train only the critics (and cost critics) before
            the actor and the temperature join: fine-tuning a pretrained actor on a fresh
            critic's gradients would first undo the pretraining.
        buffer_size: replay buffer capacity in transitions.
        collector_workers: env processes. 1: the env steps in this process (``Collector``;
            its cloth in threads). W > 1: ``MultiSyncCollector`` over W worker processes,
            each an env of ``1 / W`` of the slots (:func:`worker_share`: one cloth thread,
            its own seed) and its own copy of the collect policy, whose weights are sent
            to them after every batch's updates (``update_policy_weights_``); anything
            frozen inside the env (a vision encoder) stays as each worker built it.
        collector_async: with ``collector_workers`` > 1, ``MultiAsyncCollector``: each
            batch is one worker's, taken as it is ready, while the others go on
            collecting with the weights they last got (about 2x the frames/s of
            ``MultiSyncCollector`` here, ``bench/collect.py``). Off-policy SAC takes such
            data, but the order of the workers' batches depends on timing, so a seed no
            longer reproduces a run; hence off by default.
        storage: ``"memory"`` (``LazyTensorStorage``) or ``"memmap"``
            (``LazyMemmapStorage`` under ``out_dir/replay``, for buffers larger than RAM).
        gamma: discount factor of the TD(0) target.
        target_update: polyak rate ``tau`` of the target Q nets (``SoftUpdate``).
        lr_actor: Adam learning rate of the actor.
        lr_critic: Adam learning rate of the two Q nets.
        lr_alpha: Adam learning rate of ``log_alpha`` (unused when ``fixed_alpha``).
        alpha_init: initial entropy temperature.
        fixed_alpha: keep the temperature at ``alpha_init``.
        max_alpha: an upper bound on the learned temperature (TorchRL's ``max_alpha``);
            ``None``: unbounded. With the BC anchor the actor's scale sits at its floor,
            below any entropy target, so an unbounded temperature grows by a factor ``e``
            every ``1 / lr_alpha`` updates until it outweighs the anchor.
        target_entropy: the temperature's entropy target; ``"auto"`` is ``-action_dim``.
        bc_weight: weight of the behaviour-cloning term added to the actor loss when a
            sampled batch holds ``"teacher_action"``; 0 turns it off.
        bc_loss: the term: ``"nll"``, ``-log pi(teacher_action | s)``
            (:func:`~fcvp_rl.algos.teacher.teacher_nll`; it pins the actor's scale at
            its floor), or ``"mse"``, the squared distance of the actor's deterministic
            action to the teacher's (:func:`~fcvp_rl.algos.teacher.teacher_mse`, TD3+BC's;
            the scale is left to the temperature).
        eval_every: frames between calls of ``evaluate`` (and once at the end); 0: never.
        patience: evaluations in a row without an improvement beyond the last
            improvement's 95% interval before training stops as converged
            (:class:`Convergence`; the budget is then the frames collected so far); 0:
            train to ``total_frames``, the frame cap.
        checkpoint_every: frames between ``last.pt`` checkpoints (and one at the end);
            0: only at the end.
        snapshot_episodes: training-env episode counts at which the collect policy is
            saved as ``snapshots/episodes_<n>.pt`` (``best.pt``'s format, so a head's
            ``checkpoint_path``): points of a learning curve in episodes, whatever the
            early stopping picks. A count the envs' first episodes reach (``n`` at most
            the envs) is the starting policy. ``last.pt`` is saved with each, so a resumed run
            never writes one twice.
        snapshot_frames: the same at frame counts (``snapshots/frames_<n>.pt``, saved
            after the first batch that reaches ``n``): a head at another method's
            sim-B budget counted in env steps (the figure's equal-data rows).
        logger: a TorchRL logger type (``"csv"``, ``"tensorboard"``, ``"wandb"``,
            ``"mlflow"``) or ``""`` for none.
        seed: seed of torch and of the env (offset by the frame count on resume).
        device: where the losses, optimisers and replay storage live.
        cost_limit: SAC-Lagrangian only (a ``cost_critic`` given): the per-step cost
            budget ``d``; the multiplier compares the cost critic's discounted cost-to-go
            with ``d / (1 - gamma)``.
        lagrange_init: SAC-Lagrangian's initial multiplier.
        lr_lagrange: Adam learning rate of the log-multiplier.
        lr_cost_critic: Adam learning rate of the cost critics.
        lagrange_max: an upper bound on the multiplier (a bounded multiplier); ``None``:
            none.
        multiplier: ``"gradient"`` (the learned, log-parameterised multiplier) or
            ``"pid"`` (Stooke et al.'s PID Lagrangian with gains ``pid_kp``, ``pid_ki``,
            ``pid_kd``; :class:`~fcvp_rl.algos.sac_lagrangian.SACLagrangianLoss`).

    Examples:
        >>> cfg = SACConfig(total_frames=2_000, frames_per_batch=100, init_random_frames=200)
        >>> cfg.updates_per_batch, cfg.target_entropy
        (100, 'auto')
    """

    total_frames: int = 100_000
    frames_per_batch: int = 1_000
    init_random_frames: int = 5_000
    batch_size: int = 64
    updates_per_batch: int = 100
    critic_warmup: int = 0
    collector_workers: int = 1
    collector_async: bool = False
    buffer_size: int = 100_000
    storage: str = "memory"
    gamma: float = 0.99
    target_update: float = 0.005
    lr_actor: float = 3e-4
    lr_critic: float = 3e-4
    lr_alpha: float = 3e-4
    alpha_init: float = 1.0
    fixed_alpha: bool = False
    max_alpha: float | None = None
    target_entropy: float | str = "auto"
    bc_weight: float = 0.0
    bc_loss: str = "nll"
    eval_every: int = 10_000
    patience: int = 0
    checkpoint_every: int = 10_000
    snapshot_episodes: tuple[int, ...] = ()
    snapshot_frames: tuple[int, ...] = ()
    logger: str = "csv"
    seed: int = 0
    device: str = "cpu"
    cost_limit: float = 0.0
    lagrange_init: float = 1.0
    lr_lagrange: float = 1e-3
    lagrange_max: float | None = None
    multiplier: str = "gradient"
    pid_kp: float = 0.0
    pid_ki: float = 0.0
    pid_kd: float = 0.0
    lr_cost_critic: float = 3e-4

    def __post_init__(self) -> None:
        for name in ("snapshot_episodes", "snapshot_frames"):
            object.__setattr__(self, name, tuple(int(n) for n in getattr(self, name)))
        if self.collector_workers < 1:
            raise ValueError(f"collector_workers must be >= 1, got {self.collector_workers}")
        if self.bc_loss not in BC_LOSSES:
            raise ValueError(f"bc_loss must be one of {sorted(BC_LOSSES)}, got {self.bc_loss!r}")
        if self.multiplier not in ("gradient", "pid"):
            raise ValueError(f"multiplier must be 'gradient' or 'pid', got {self.multiplier!r}")
        if self.max_alpha is not None and not self.max_alpha >= self.alpha_init:
            raise ValueError(
                f"max_alpha ({self.max_alpha}) must be >= alpha_init ({self.alpha_init})"
            )


def worker_share(num_envs: int, seed: int, worker: int = 0, workers: int = 1) -> dict[str, int]:
    """The env keywords of one of ``workers`` collector processes: its share of the
    ``num_envs`` slots, a seed of its own and, with several, one cloth thread (the cores
    are the processes'); a trainer's ``make_env(worker, workers)`` passes them on.

    Examples:
        >>> worker_share(16, seed=0)
        {'num_envs': 16, 'seed': 0}
        >>> worker_share(16, seed=0, worker=1, workers=2)
        {'num_envs': 8, 'seed': 1000, 'cloth_workers': 1}
    """
    if num_envs % workers:
        raise ValueError(f"{num_envs} env slots do not split over {workers} collector workers")
    if workers == 1:
        return {"num_envs": num_envs, "seed": seed}
    return {"num_envs": num_envs // workers, "seed": seed + 1000 * worker, "cloth_workers": 1}


class SharedEncoderSACLoss(SACLoss):
    """SAC whose actor and twin critics are heads over one encoder's output (DrQ).

    Each call runs the encoder on the batch's observations (with gradients) and, with its
    Polyak-averaged target copy, on ``"next"`` (without), writing the encoder's
    ``out_keys`` into the batch; then :class:`~torchrl.objectives.SACLoss` runs on the
    heads. The encoder learns from the critics' loss (and a behaviour-cloning term, which
    reads the written features), never from the actor's: the actor loss sees the
    features detached, or it would move the encoder toward features the critics value
    highly. The target encoder gives both the next action and the target Q (one pass).
    :func:`make_optimizers` puts the encoder in the critics' optimiser; ``SoftUpdate``
    moves its target copy at the critics' rate.

    Args:
        encoder: reads the observation keys, writes the features the heads read.
        actor_network: the actor head; ``qvalue_network``: the critic head.
        **kwargs: :class:`~torchrl.objectives.SACLoss`'s.

    Examples:
        >>> from fcvp_rl.models.policies import frozen_heads, make_actor
        >>> encoder, head, critic = frozen_heads(make_actor(), shared=True)
        >>> loss = SharedEncoderSACLoss(encoder, head, critic, num_qvalue_nets=2)
        >>> sorted(k for k, _ in loss.named_children() if "encoder" in k)
        ['encoder_network_params', 'target_encoder_network_params']
    """

    def __init__(self, encoder: TensorDictModule, actor_network, qvalue_network, **kwargs) -> None:
        super().__init__(actor_network, qvalue_network, **kwargs)
        self.convert_to_functional(encoder, "encoder_network", create_target_params=True)
        self.feature_keys = list(encoder.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # the module holds the online parameters (the loss's are the same tensors, on the
        # device the modules were moved to before the loss: train_sac's order)
        self.encoder_network(tensordict)
        # swapped in as plain tensors (``.data``): a TensorDictParams swapped in would take
        # the module's parameters back into the target on leaving, aliasing the two
        target = self.target_encoder_network_params.data
        with torch.no_grad(), target.to_module(self.encoder_network):
            self.encoder_network(tensordict.get("next"))
        return super().forward(tensordict)

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict]:
        detached = tensordict.clone(False)
        for key in self.feature_keys:
            detached.set(key, tensordict.get(key).detach())
        return super().actor_loss(detached)


def make_loss(
    cfg: SACConfig,
    actor: ProbabilisticActor,
    qvalue: TensorDictModule,
    action_spec=None,
    cost_critic: TensorDictModule | None = None,
    shared_encoder: TensorDictModule | None = None,
) -> SACLoss:
    """The SAC loss with two Q nets (and their target copies) and a TD(0) value estimator;
    with a ``cost_critic``, SAC-Lagrangian
    (:class:`~fcvp_rl.algos.sac_lagrangian.SACLagrangianLoss`); with a
    ``shared_encoder``, :class:`SharedEncoderSACLoss`.

    Args:
        cfg: the hyperparameters.
        actor: a ``ProbabilisticActor`` with a ``TanhNormal`` head, ``return_log_prob=True``.
        qvalue: a ``TensorDictModule`` reading observations and ``"action"``, writing
            ``"state_action_value"``; ``SACLoss`` makes two freshly initialised copies.
        action_spec: the unbatched action spec (for ``target_entropy="auto"``); by
            default the actor's.
        cost_critic: a Q-network on ``cost`` writing ``state_action_cost_value``.
        shared_encoder: a trained encoder whose outputs ``actor`` and ``qvalue`` read
            (not with a ``cost_critic``).

    Returns:
        The loss module, on ``cfg.device``.

    Raises:
        ValueError: both ``cost_critic`` and ``shared_encoder``.
    """
    common = dict(
        num_qvalue_nets=2,
        loss_function="l2",  # the SAC paper's squared Bellman error
        alpha_init=cfg.alpha_init,
        fixed_alpha=cfg.fixed_alpha,
        max_alpha=cfg.max_alpha,
        target_entropy=cfg.target_entropy,
        action_spec=action_spec,
    )
    if cost_critic is not None and shared_encoder is not None:
        raise ValueError("a shared encoder is not supported with SAC-Lagrangian's cost critic")
    if shared_encoder is not None:
        loss = SharedEncoderSACLoss(shared_encoder, actor, qvalue, **common)
    elif cost_critic is None:
        loss = SACLoss(actor, qvalue, **common)
    else:

        limit = discounted_cost_limit(cfg.cost_limit, cfg.gamma)
        pid = (cfg.pid_kp, cfg.pid_ki, cfg.pid_kd) if cfg.multiplier == "pid" else None
        loss = SACLagrangianLoss(actor, qvalue, cost_critic, cost_limit=limit,
                                 lagrange_init=cfg.lagrange_init,
                                 lagrange_max=cfg.lagrange_max, pid=pid,
                                 **common)  # fmt: skip
    loss.make_value_estimator(gamma=cfg.gamma)
    return loss.to(cfg.device)


def make_optimizers(cfg: SACConfig, loss: SACLoss) -> dict[str, torch.optim.Adam]:
    """One Adam per part: ``actor``, ``critic`` (with a shared encoder, which the
    critics' loss trains), (unless ``fixed_alpha``) ``alpha`` and, for SAC-Lagrangian,
    ``cost_critic`` and ``lagrange``."""
    critic = [*loss.qvalue_network_params.values(True, True)]
    if isinstance(loss, SharedEncoderSACLoss):
        critic += loss.encoder_network_params.values(True, True)
    optimizers = {
        "actor": torch.optim.Adam(loss.actor_network_params.values(True, True), cfg.lr_actor),
        "critic": torch.optim.Adam(critic, cfg.lr_critic),
    }
    if not cfg.fixed_alpha:
        optimizers["alpha"] = torch.optim.Adam([loss.log_alpha], cfg.lr_alpha)
    if hasattr(loss, "cost_network_params"):
        optimizers["cost_critic"] = torch.optim.Adam(
            loss.cost_network_params.values(True, True), cfg.lr_cost_critic
        )
    if hasattr(loss, "log_lagrange"):  # a PID multiplier has nothing to optimise
        optimizers["lagrange"] = torch.optim.Adam([loss.log_lagrange], cfg.lr_lagrange)
    return optimizers


def sac_update(
    loss_module: SACLoss,
    optimizers: dict[str, torch.optim.Optimizer],
    batch: TensorDictBase,
    target_updater: SoftUpdate | None = None,
    *,
    bc_weight: float = 0.0,
    bc_loss: str = "nll",
    update: int = 0,
    train_actor: bool = True,
) -> dict[str, float]:
    """One gradient step of every part of SAC on ``batch``, then the target nets' step.

    The actor loss is computed on detached Q params and the Q target without gradients,
    so one backward pass of the summed losses gives each optimiser its own gradient.

    Args:
        loss_module: from :func:`make_loss`.
        optimizers: from :func:`make_optimizers`.
        batch: sampled transitions.
        target_updater: the ``SoftUpdate`` of ``loss_module``'s target Q nets.
        bc_weight: weight of the behaviour-cloning term, applied when ``batch`` has
            ``"teacher_action"``.
        bc_loss: the term's name in :data:`~fcvp_rl.algos.teacher.BC_LOSSES`.
        update: the update's number, for the error message.
        train_actor: ``False`` leaves the actor, the temperature and the multiplier
            as they are (critic warm-up): only the critics' losses are stepped.

    Returns:
        The losses, ``alpha`` and ``entropy`` as floats (``loss_bc`` with the BC term).

    Raises:
        FloatingPointError: a loss is NaN/inf; no parameter has been changed.
    """
    out = loss_module(batch)
    losses = {k: out[k] for k in out.keys() if k.startswith("loss_")}  # noqa: SIM118 (a TensorDict)
    critics = ("loss_qvalue", "loss_cost_qvalue")
    total = sum(v for k, v in losses.items() if train_actor or k in critics)
    if bc_weight > 0 and TEACHER_KEY in batch and train_actor:
        losses["loss_bc"] = BC_LOSSES[bc_loss](loss_module.actor_network, batch)
        total = total + bc_weight * losses["loss_bc"]
    bad = [k for k, v in losses.items() if not torch.isfinite(v).all()]
    if bad:
        values = {k: v.item() for k, v in losses.items()}
        raise FloatingPointError(f"SAC update {update}: non-finite {bad} in {values}")
    stepped = optimizers if train_actor else {
        k: v for k, v in optimizers.items() if k in ("critic", "cost_critic")
    }  # fmt: skip
    for opt in optimizers.values():
        opt.zero_grad(set_to_none=True)
    total.backward()
    for opt in stepped.values():
        opt.step()
    if target_updater is not None:
        target_updater.step()
    logs = {k: v.item() for k, v in losses.items()}
    logs.update({k: float(out[k]) for k in ("alpha", "entropy", "lagrange", "cost_value")
                 if k in out.keys()})  # noqa: SIM118  # fmt: skip
    return logs


def stored_keys(
    actor: TensorDictModule,
    qvalue: TensorDictModule,
    cost_critic: TensorDictModule | None = None,
    shared_encoder: TensorDictModule | None = None,
) -> list:
    """What the loss reads from a transition: the heads' (and a shared encoder's) inputs
    now and next, less what the shared encoder writes, the action, reward (and ``cost``)
    and done flags, and ``teacher_action`` (kept when present)."""
    readers = [actor, qvalue, cost_critic, shared_encoder]
    made = set() if shared_encoder is None else set(shared_encoder.out_keys)
    inputs = (k for m in readers if m is not None for k in m.in_keys)
    obs = list(dict.fromkeys(k for k in inputs if k != "action" and k not in made))
    signals = ("reward", "done", "terminated") + (() if cost_critic is None else ("cost",))
    flags = [("next", k) for k in signals]
    return ["action", "teacher_action", *obs, *[("next", k) for k in obs], *flags]


TRAINING_COST = {"violation_sum": 0.0, "limit_passes": 0, "peak_force": 0.0}
"""What a run's training episodes cost the person (sim B stands in for one): the summed
force violation ``max(0, f - tau)`` over every step collected, N, the steps past the
safety limit (each ends its episode), and the peak force, N. Read off the env's metrics
``force_violation``, ``safety_stop`` and ``force`` when its view keeps them (the heads'
trainer does; the learner never reads them)."""


COST_METRICS = ("force_violation", "safety_stop", "force")
"""The env metrics :data:`TRAINING_COST` is read from."""


def costed(data: TensorDictBase) -> bool:
    """Whether collected ``data`` keeps the metrics of :data:`TRAINING_COST`."""
    return all(k in data["next"] for k in COST_METRICS)


def _add_training_cost(cost: dict[str, Any], step: TensorDictBase) -> None:
    if not all(k in step for k in COST_METRICS):
        return
    cost["violation_sum"] += float(step["force_violation"].sum())
    cost["limit_passes"] += int(step["safety_stop"].sum())
    cost["peak_force"] = max(cost["peak_force"], float(step["force"].max()))


@dataclass
class Convergence:
    """The convergence rule of every RL trainer (``docs/training.md``): a validation
    improves only when it is better than the one that last improved beyond a 95%
    interval; after ``patience`` validations in a row without one, training has
    converged (and stops; the frame cap stops it otherwise).

    A validator that reports its per-episode scores (on the same episodes each time, as
    the heads' fixed schedule of training bodies is) is judged **paired**: it improves when
    the 95% interval of its gain over the reference, episode by episode (stratified by
    region: the mean over regions of the mean gain), lies wholly above zero. The
    episodes' own spread cancels out of the gain, so a steady improvement shows long
    before the scores' own intervals part (16 validation episodes give a score interval
    about 0.4 wide). Otherwise its score must lie above the upper end of the reference's
    interval (``score_high``); a validator with neither is judged on its point score.

    Args:
        patience: validations in a row without an improvement that stop training
            (0: never; train to the frame cap).
        reference: the score that last improved, ``None`` before the first validation.
        reference_high: the upper end of its interval.
        stale: validations since it.
        reference_episodes: its per-episode scores (``None``: not paired).
        regions: the region of each of those episodes.

    Examples:
        >>> rule = Convergence(patience=2)
        >>> [rule.update(s, s + 0.1) for s in (0.5, 0.55, 0.7, 0.75, 0.76)]
        [True, False, True, False, False]
        >>> rule.converged, rule.reference
        (True, 0.7)
        >>> paired = Convergence(patience=2)
        >>> base = [0.2, 0.9, 0.4, 0.7] * 4  # a wide spread across episodes
        >>> [paired.update(sum(e) / 16, None, e, [0, 1, 2, 3] * 4)
        ...  for e in ([x + d for x in base] for d in (0.0, 0.05, 0.1, 0.1))]
        [True, True, True, False]
    """

    patience: int
    reference: float | None = None
    reference_high: float | None = None
    stale: int = 0
    reference_episodes: list[float] | None = None
    regions: list[int] | None = None

    def update(self, score: float, high: float | None = None,
               episodes: list[float] | None = None,
               regions: list[int] | None = None) -> bool:  # fmt: skip
        """Takes one validation's score, its interval's upper end and (paired) its
        per-episode scores with their regions; whether it improved."""
        ref = self.reference_episodes
        if self.reference is None:
            improved = True
        elif episodes is not None and ref is not None and len(episodes) == len(ref):
            improved = paired_gain_low(episodes, ref, regions or [0] * len(ref)) > 0
        else:
            bar = self.reference_high if self.reference_high is not None else self.reference
            improved = score > bar
        if improved:
            self.reference, self.stale = score, 0
            self.reference_high = high if high is not None else score
            self.reference_episodes = None if episodes is None else [float(e) for e in episodes]
            self.regions = None if regions is None else [int(r) for r in regions]
            return True
        self.stale += 1
        return False

    @property
    def converged(self) -> bool:
        return bool(self.patience) and self.stale >= self.patience


def paired_gain_low(episodes: list[float], reference: list[float], regions: list[int]) -> float:
    """The lower end of the 95% interval of ``episodes``' mean gain over ``reference``,
    episode by episode (the same episodes), stratified by region (the mean over regions of
    each region's mean gain; :func:`fcvp_rl.core.stats.interval`)."""
    gains: dict[int, list[float]] = {}
    for e, r, region in zip(episodes, reference, regions, strict=True):
        gains.setdefault(int(region), []).append(float(e) - float(r))
    return interval([gains[r] for r in sorted(gains)], "mean")["ci"][0]


def train_sac(
    cfg: SACConfig,
    make_env: Callable[[], EnvBase],
    actor: ProbabilisticActor,
    qvalue: TensorDictModule,
    out_dir: str | Path,
    *,
    policy_config: dict,
    collect_policy: TensorDictModule | None = None,
    encoder: TensorDictModule | None = None,
    shared_encoder: TensorDictModule | None = None,
    cost_critic: TensorDictModule | None = None,
    evaluate: Callable[[TensorDictModule], dict] | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Trains ``actor`` and ``qvalue`` with SAC on the env ``make_env()`` builds.

    Args:
        cfg: the hyperparameters.
        make_env: builds the batched training env (a policy view: the heads must read
            only what a deployed policy may); with ``cfg.collector_workers`` > 1 it is
            called as ``make_env(worker=i, workers=W)`` in each worker process (and in
            this one for the specs) and builds that worker's share (:func:`worker_share`).
        actor: a ``ProbabilisticActor`` over a ``TanhNormal``; trained in place.
        qvalue: the critic template; ``SACLoss`` trains two copies of it (the module
            passed is left untrained: the critics are in ``last.pt``'s ``"qvalue"``).
        out_dir: where ``last.pt``, ``best.pt``, the saved replay buffer and the logs go.
        policy_config: plain data from which a loader rebuilds ``collect_policy``;
            stored in every checkpoint as ``config["policy"]``.
        collect_policy: what the collector runs and ``evaluate`` scores, from env
            observations to ``"action"``; by default ``actor``. With an ``encoder`` it is
            the encoder followed by the actor (sharing the actor's parameters).
        encoder: a frozen module applied (``torch.no_grad()``, eval mode) to every
            collected batch and its ``"next"``; the buffer keeps its outputs for the heads
            (or for ``shared_encoder``: e.g. the PointNet++ geometry).
        shared_encoder: trained with the critics (:class:`SharedEncoderSACLoss`):
            ``actor`` and ``qvalue`` are heads over its outputs, computed in each update;
            ``collect_policy`` is then the whole actor (sharing the parameters).
        cost_critic: makes it SAC-Lagrangian: a cost Q-network template (writing
            ``state_action_cost_value``) on the env's ``("next", "cost")``, with
            ``cfg.cost_limit``, ``lagrange_init`` and ``lr_lagrange``.
        evaluate: scores a policy, returns floats with a ``"score"`` key (and, for the
            paired convergence rule, ``"episodes"``: the per-episode scores on the same
            episodes each call, with ``"regions"``: their regions); the best score's
            ``collect_policy`` weights go to ``best.pt``.
        resume: continue from ``out_dir/last.pt`` and its replay buffer (modules,
            optimisers, target nets, temperature, counters, best score, torch RNG). The
            env restarts its episodes; logs are appended, so the steps a crashed run
            logged after its last checkpoint appear twice.
        progress: show a tqdm bar over frames.

    Returns:
        ``frames``, ``updates``, ``episodes`` (episodes begun in the training env: the
        trajectories it used), ``best_score`` (``None`` without ``evaluate``),
        ``stopped_early`` (``patience`` ran out), ``wall_s`` (all sessions of the run)
        and ``paths`` (``last``, ``best``, ``logs``).

    Raises:
        CheckpointError: ``resume`` without a usable ``out_dir/last.pt`` (missing,
            corrupt, of other module shapes, or its replay buffer missing).
        FileExistsError: not ``resume`` and ``out_dir`` holds a ``last.pt`` already.
        FloatingPointError: a loss went non-finite (nothing is written for that update).
    """
    started, commit = time.perf_counter(), git_commit()  # the code that runs, not a later HEAD
    out_dir = Path(out_dir)
    if not resume and (out_dir / "last.pt").exists():
        raise FileExistsError(f"{out_dir} holds a run already: pass resume=True or a new out_dir")
    torch.manual_seed(cfg.seed)
    workers = cfg.collector_workers
    env = make_env() if workers == 1 else make_env(worker=0, workers=workers)
    collect_policy = (actor if collect_policy is None else collect_policy).to(cfg.device)
    if encoder is not None:  # frozen: eval mode too, so no normalisation statistic moves
        encoder.requires_grad_(False).eval()
    loss_module = make_loss(cfg, actor, qvalue, env.action_spec_unbatched, cost_critic,
                            shared_encoder)  # fmt: skip
    run = _Run(cfg, out_dir, commit, started, policy_config, collect_policy, loss_module,
               SoftUpdate(loss_module, tau=cfg.target_update), make_optimizers(cfg, loss_module),
               _make_replay_buffer(cfg, out_dir), evaluate)  # fmt: skip
    run.episodes = int(env.batch_size.numel()) * workers  # the episodes the envs begin with
    run.start(resume)
    keys = stored_keys(actor, qvalue, cost_critic, shared_encoder)

    if run.frames == 0:  # counts the envs' first episodes already reach: the starting policy
        run.snapshot(0, 0)
    if run.frames < cfg.total_frames:
        collector = _make_collector(cfg, env, make_env, collect_policy, run.frames)
        bar = tqdm(total=cfg.total_frames, initial=run.frames, disable=not progress, desc="sac")
        for data in collector:
            before, begun = run.store(data.reshape(-1), keys, encoder)  # rollouts: [env, time]
            stats = {}
            if run.frames >= cfg.init_random_frames:
                stats = run.learn()
                collector.update_policy_weights_()  # the workers act with the new weights
            run.log_batch(data, stats)
            bar.update(run.frames - before)
            bar.set_postfix(reward=f"{float(data['next', 'reward'].mean()):.3f}",
                            updates=run.updates)  # fmt: skip
            snapped = run.snapshot(before, begun)
            if evaluate is not None and _crossed(before, run.frames, cfg.eval_every):
                run.validate()
            # checkpointed at a snapshot too: resumed, the run never passes its count again,
            # which would write over it with another branch's policy
            if snapped or _crossed(before, run.frames, cfg.checkpoint_every):
                run.save_last()
            if run.rule.converged:
                break  # converged (docs/training.md): the budget is what ran
        bar.close()
        collector.shutdown()
    if evaluate is not None and run.evaluated_at != run.frames:
        run.validate()
    if run.saved_at != run.frames or not (out_dir / "last.pt").is_file():
        run.save_last()
    return run.summary()


def _make_collector(cfg: SACConfig, env: EnvBase, make_env: Callable[..., EnvBase],
                    policy: TensorDictModule, frames: int) -> Any:  # fmt: skip
    """The collector of the frames left: over ``env``, or (``collector_workers`` > 1) over
    spawned workers that each build their share with ``make_env``; seeded by the frames
    done, so a resumed run sees new episodes."""
    common = dict(
        frames_per_batch=cfg.frames_per_batch,
        total_frames=cfg.total_frames - frames,
        init_random_frames=max(0, cfg.init_random_frames - frames),
        policy_device=cfg.device,  # the env keeps its own device
        storing_device=cfg.device,
        auto_register_policy_transforms=False,  # feed-forward policies: leave the env as is
    )
    workers = cfg.collector_workers
    if workers == 1:
        collector = Collector(env, policy, **common)
    else:  # spawned workers: the factory is cloudpickled (trainers pass closures)
        env.close()
        kind = MultiAsyncCollector if cfg.collector_async else MultiSyncCollector
        collector = kind(
            [CloudpickleWrapper(make_env)] * workers,
            policy,
            create_env_kwargs=[{"worker": i, "workers": workers} for i in range(workers)],
            **common,
        )
    collector.set_seed(cfg.seed + frames)
    return collector


@dataclass
class _Run:
    """One :func:`train_sac` run: its learner, its counters and what it writes, each step
    of the loop a method (store a batch, learn, log, snapshot, validate, checkpoint)."""

    cfg: SACConfig
    out_dir: Path
    commit: str | None
    started: float
    policy_config: dict
    collect_policy: TensorDictModule
    loss_module: SACLoss
    target_updater: SoftUpdate
    optimizers: dict[str, torch.optim.Optimizer]
    replay_buffer: TensorDictReplayBuffer
    evaluator: Callable[[TensorDictModule], dict] | None
    frames: int = 0
    updates: int = 0
    episodes: int = 0
    best_score: float | None = None
    past_wall: float = 0.0
    cost: dict[str, Any] = field(default_factory=lambda: dict(TRAINING_COST))
    rule: Convergence = field(default_factory=lambda: Convergence(0))
    evaluated_at: int = 0
    saved_at: int = 0
    logger: Any = None

    def start(self, resume: bool) -> None:
        """Restores a resumed run's state, sets up the rule and the logger."""
        meta: dict[str, Any] = {}
        if resume:
            meta = _restore(self.out_dir, self.collect_policy, self.loss_module,
                            self.optimizers, self.replay_buffer)  # fmt: skip
            self.frames, self.updates = meta["frames"], meta["updates"]
            self.best_score, self.past_wall = meta["best_score"], meta["wall_s"]
            self.episodes += meta.get("episodes", 0)  # the resumed env begins its episodes anew
            self.cost.update(meta.get("training_cost", {}))
        # a checkpoint of before the rule's interval resumes against its best score
        self.rule = Convergence(
            self.cfg.patience, meta.get("reference_score", meta.get("best_score")),
            meta.get("reference_high"), meta.get("stale_evaluations", 0),
            meta.get("reference_episodes"), meta.get("reference_regions"),
        )  # fmt: skip
        self.evaluated_at = self.saved_at = self.frames
        if self.cfg.logger:  # a fresh run drops the rows of one stopped before its first checkpoint
            _drop_rows_after(self.out_dir / "logs", self.frames)
            self.logger = get_logger(self.cfg.logger, logger_name=str(self.out_dir),
                                     experiment_name="logs")  # fmt: skip

    def store(self, data: TensorDictBase, keys: list, encoder: TensorDictModule | None) -> tuple:
        """Adds a collected batch to the buffer (through the frozen ``encoder``) and counts
        its frames, the episodes it began and what it cost; returns the frames and the
        episodes before it."""
        if encoder is not None:
            with torch.no_grad():
                encoder(data)
                encoder(data["next"])
        _check_keys(data, keys)
        self.replay_buffer.extend(data.select(*keys, strict=False))
        before, begun = self.frames, self.episodes
        self.frames += data.numel()
        _add_training_cost(self.cost, data["next"])
        self.episodes += int(data["next", "done"].sum())  # each end begins the next
        return before, begun

    def learn(self) -> dict[str, list[float]]:
        """``updates_per_batch`` SAC updates on replayed batches; their losses."""
        cfg, stats = self.cfg, {}
        for _ in range(cfg.updates_per_batch):
            batch = self.replay_buffer.sample().to(cfg.device)
            out = sac_update(self.loss_module, self.optimizers, batch, self.target_updater,
                             bc_weight=cfg.bc_weight, bc_loss=cfg.bc_loss, update=self.updates,
                             train_actor=self.updates >= cfg.critic_warmup)  # fmt: skip
            self.updates += 1
            for k, v in out.items():
                stats.setdefault(k, []).append(v)
        return stats

    def log(self, scalars: dict[str, float]) -> None:
        if self.logger is not None:
            for name, value in scalars.items():
                self.logger.log_scalar(name, value, step=self.frames)

    def log_batch(self, data: TensorDictBase, stats: dict[str, list[float]]) -> None:
        paid = {f"cost/{k}": v for k, v in self.cost.items()} if costed(data) else {}
        self.log({"train/reward": float(data["next", "reward"].mean()),
                  "train/updates": self.updates, "train/episodes": self.episodes,
                  **{f"train/{k}": sum(v) / len(v) for k, v in stats.items()}, **paid})  # fmt: skip

    def snapshot(self, before: int, begun: int) -> list[str]:
        """Saves the actor at each snapshot count the last batch passed; their names."""
        cfg = self.cfg
        snapped = [f"episodes_{n}" for n in cfg.snapshot_episodes if begun < n <= self.episodes]
        snapped += [f"frames_{n}" for n in cfg.snapshot_frames if before < n <= self.frames]
        for name in snapped:  # once past the count, after this batch's updates
            path = self.out_dir / "snapshots" / f"{name}.pt"
            path.parent.mkdir(exist_ok=True)
            self.checkpoint(path, {"actor": self.collect_policy.state_dict()})
        return snapped

    def validate(self) -> None:
        """Scores the policy, logs it, updates the rule; keeps the best actor in ``best.pt``."""
        self.evaluated_at = self.frames
        scores = dict(self.evaluator(self.collect_policy))
        paired = scores.pop("episodes", None), scores.pop("regions", None)  # per-episode scores
        scores = {k: float(v) for k, v in scores.items()}
        if "score" not in scores:
            raise KeyError(f"evaluate must return a 'score', got {sorted(scores)}")
        self.log({f"eval/{k}": v for k, v in scores.items()})
        self.rule.update(scores["score"], scores.get("score_high"), *paired)
        if self.best_score is None or scores["score"] > self.best_score:  # the best head is kept
            self.best_score = scores["score"]
            self.checkpoint(self.out_dir / "best.pt", {"actor": self.collect_policy.state_dict()})

    def wall_s(self) -> float:
        return self.past_wall + time.perf_counter() - self.started

    def checkpoint(self, path: Path, state: dict[str, Any]) -> None:
        rule = self.rule
        meta = {"frames": self.frames, "updates": self.updates, "best_score": self.best_score,
                "commit": self.commit, "wall_s": self.wall_s(), "episodes": self.episodes,
                "stale_evaluations": rule.stale, "reference_score": rule.reference,
                "training_cost": self.cost, "reference_high": rule.reference_high,
                "reference_episodes": rule.reference_episodes,
                "reference_regions": rule.regions}  # fmt: skip
        config = {"policy": self.policy_config, "sac": asdict(self.cfg)}
        save_checkpoint(path, "sac", config, state, meta)

    def save_last(self) -> None:
        """``last.pt``: everything a resumed run needs, with the replay buffer beside it."""
        self.saved_at = self.frames
        buffer_dir = _dump_buffer(self.replay_buffer, self.out_dir, self.frames)
        loss = self.loss_module
        state = {
            "actor": self.collect_policy.state_dict(),
            "qvalue": loss.qvalue_network_params.data.flatten_keys(".").to_dict(),
            "loss": loss.state_dict(),
            "optimizers": {k: opt.state_dict() for k, opt in self.optimizers.items()},
            "rng": torch.get_rng_state(),
            "buffer": buffer_dir.name,
        }
        self.checkpoint(self.out_dir / "last.pt", state)
        _remove_stale_buffers(self.out_dir, keep=buffer_dir)

    def summary(self) -> dict[str, Any]:
        best = self.out_dir / "best.pt"
        return {
            "frames": self.frames,
            "updates": self.updates,
            "episodes": self.episodes,
            "training_cost": self.cost,
            "best_score": self.best_score,
            "stopped_early": self.rule.converged,
            "stop_reason": "converged" if self.rule.converged else "frame cap",
            "wall_s": self.wall_s(),
            "paths": {
                "last": self.out_dir / "last.pt",
                "best": best if best.is_file() else None,
                "logs": self.out_dir / "logs" if self.logger is not None else None,
            },
        }


def _crossed(before: int, after: int, every: int) -> bool:
    """Whether a multiple of ``every`` lies in ``(before, after]``."""
    return every > 0 and after // every > before // every


def _check_keys(data: TensorDictBase, keys: list) -> None:
    present = set(data.keys(True))
    missing = [k for k in keys if k != "teacher_action" and k not in present]
    if missing:
        raise KeyError(
            f"the SAC heads read {missing}, which the collected data lacks "
            "(a privileged key hidden by the policy view, or an encoder output without "
            "its encoder?)"
        )


# ---------------------------------------------------------------------- replay buffer files


def _make_replay_buffer(cfg: SACConfig, out_dir: Path) -> TensorDictReplayBuffer:
    if cfg.storage == "memory":
        storage = LazyTensorStorage(cfg.buffer_size, device=cfg.device)
    elif cfg.storage == "memmap":
        # the scratch files are working memory: a resumed run overwrites the last one's
        storage = LazyMemmapStorage(cfg.buffer_size, scratch_dir=out_dir / "replay", existsok=True)
    else:
        raise ValueError(f"storage must be 'memory' or 'memmap', got {cfg.storage!r}")
    return TensorDictReplayBuffer(storage=storage, batch_size=cfg.batch_size)


def _dump_buffer(replay_buffer: TensorDictReplayBuffer, out_dir: Path, frames: int) -> Path:
    """Writes the buffer to ``out_dir/buffer_<frames>``: dumped to a temporary folder,
    renamed into place, so a crash mid-dump leaves the last good one (which ``last.pt``
    names) intact."""
    final = out_dir / f"buffer_{frames:010d}"
    tmp = out_dir / f".{final.name}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    replay_buffer.dumps(tmp)
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    return final


def _remove_stale_buffers(out_dir: Path, keep: Path) -> None:
    """Removes older saved buffers and the leftovers of interrupted dumps."""
    for path in [*out_dir.glob("buffer_*"), *out_dir.glob(".buffer_*.tmp")]:
        if path != keep:
            shutil.rmtree(path, ignore_errors=True)


# ---------------------------------------------------------------------- resume
def _drop_rows_after(log_dir: Path, frames: int) -> None:
    """Drops the CSV logger's rows past ``frames`` (the checkpoint a run resumes from): a
    run stopped between checkpoints logged them already, and the resumed run logs those
    steps again, so without this each would appear twice. Each file is rewritten whole."""
    for path in log_dir.glob("scalars/**/*.csv"):
        rows = path.read_text().splitlines(keepends=True)
        kept = [row for row in rows if int(row.split(",", 1)[0]) <= frames]
        if len(kept) < len(rows):
            tmp = path.with_suffix(".csv.tmp")
            tmp.write_text("".join(kept))
            os.replace(tmp, path)


_ALPHA_BOUNDS = ("min_log_alpha", "max_log_alpha")
"""The buffers TorchRL's SACLoss registers for ``min_alpha`` / ``max_alpha``."""


def _restore(
    out_dir: Path,
    collect_policy: torch.nn.Module,
    loss_module: SACLoss,
    optimizers: dict[str, torch.optim.Optimizer],
    replay_buffer: TensorDictReplayBuffer,
) -> dict[str, Any]:
    """Loads ``out_dir/last.pt`` and its buffer into the modules; returns its meta.

    Everything is checked before anything is loaded; no file is written.
    """
    path = out_dir / "last.pt"
    if not path.is_file():
        raise CheckpointError(f"resume=True but there is no checkpoint at {path}")
    ckpt = load_checkpoint(path, kind="sac")
    state, meta = ckpt["state"], ckpt["meta"]
    needed = {"actor", "loss", "optimizers", "rng", "buffer"}
    if not needed <= state.keys() or not {"frames", "updates"} <= meta.keys():
        raise CheckpointError(f"{path} is not a SAC training checkpoint (a best.pt?)")
    _check_fits(collect_policy, state["actor"], path, "policy")
    # The temperature's bounds are this run's config, not state: a resumed run may set them
    # (max_alpha added to a run that had none), and they are never read from the file.
    bounds = {k: v for k, v in loss_module.state_dict().items() if k in _ALPHA_BOUNDS}
    state["loss"] = {**{k: v for k, v in state["loss"].items() if k not in _ALPHA_BOUNDS}, **bounds}
    _check_fits(loss_module, state["loss"], path, "SAC loss (actor, critics, targets)")
    if state["optimizers"].keys() != optimizers.keys():
        raise CheckpointError(
            f"{path} has optimizers {sorted(state['optimizers'])}, this run "
            f"{sorted(optimizers)} (fixed_alpha changed?)"
        )
    buffer_dir = out_dir / state["buffer"]
    if not buffer_dir.is_dir():
        raise CheckpointError(f"{path} names the replay buffer {buffer_dir}, which is missing")

    load_state(collect_policy, state["actor"], path)
    load_state(loss_module, state["loss"], path)
    for name, opt in optimizers.items():
        try:
            opt.load_state_dict(state["optimizers"][name])
        except (ValueError, KeyError) as err:
            raise CheckpointError(f"{path}: optimizer {name!r} does not fit: {err}") from err
    try:
        replay_buffer.loads(buffer_dir)
    except Exception as err:  # noqa: BLE001 - any failure to read means a bad buffer
        raise CheckpointError(f"cannot read the replay buffer {buffer_dir}: {err}") from err
    torch.set_rng_state(state["rng"])
    return {"best_score": None, "wall_s": 0.0, **meta}


def _check_fits(module: torch.nn.Module, state: dict, path: Path, what: str) -> None:
    """Raises a CheckpointError naming the keys and shapes that differ, if any."""
    own = {k: tuple(v.shape) for k, v in module.state_dict().items()}
    theirs = {k: tuple(v.shape) for k, v in state.items()}
    problems = [f"missing {k}" for k in own.keys() - theirs.keys()]
    problems += [f"unexpected {k}" for k in theirs.keys() - own.keys()]
    problems += [
        f"{k}: checkpoint {theirs[k]} vs module {own[k]}"
        for k in own.keys() & theirs.keys()
        if own[k] != theirs[k]
    ]
    if problems:
        shown = "; ".join(sorted(problems)[:5])
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise CheckpointError(
            f"checkpoint {path} does not fit this {what} (other module shapes?): {shown}{more}"
        )


__all__ = [
    "SACConfig",
    "SharedEncoderSACLoss",
    "make_loss",
    "make_optimizers",
    "sac_update",
    "train_sac",
    "worker_share",
]
