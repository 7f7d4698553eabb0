"""Supervised training of the force dynamics model on a collected dataset (paper, IV-A).

The loss is the paper's: the squared error of the predicted next force,
``||d(o_t, F_t, a_t) - f_{t+1}||^2`` (each ensemble head on its own prediction, in
units of the training target's spread), minimised with Adam on minibatches drawn from
the memory-mapped dataset (:mod:`fcvp_rl.data.dataset`, written by ``fcvp-rl collect``).

With ``lookahead = H > 1`` (:class:`~fcvp_rl.models.force_model.ForceModelConfig`) the
target of the row at step ``t`` is ``max(f_{t+1} .. f_{t+H})`` over the same trajectory,
truncated at its end (:func:`lookahead_targets`): the same data, no new collection; every
L1 error and yardstick below is then against that target.

Rows split by **body**, never by step, so validation measures new people: the rows
of ``val_bodies`` (training bodies 30-35 by default) validate, the rest train. The
held-out bodies 36-44 stay out of training and model selection altogether: a dataset
collected on them (``split=heldout``) is only scored at the end.

Each epoch is one pass over the training rows (or ``updates_per_epoch`` minibatches; on
a subset, ``trajectories_per_region``, as many as one pass over all of them, so points
of a learning curve in data differ in data, not in updates);
after it the validation L1 error (N) decides ``best.pt``, and ``patience`` epochs
without improvement stop the run. Checkpoints are atomic: ``last.pt`` (with the
optimiser and generator, which ``resume=True`` continues from) and ``best.pt``;
at the end ``force_model.pt`` holds the best weights and the final L1 errors on the
train, validation and (if given) held-out rows, with two reference errors: predicting
``f_t`` itself (persistence; it reads the unsensed ``force``, so it is a yardstick, not
a model) and predicting the training mean, and, at the data's ``tau``, the precision and
recall of "feasible" and the rank correlation for the model and persistence
(:func:`row_scores`).

The encoder's sampling and neighbour indices depend only on the clouds, so with
``cache_geometry`` they are computed once for every row before training (int16, about
6 kB a row with the ``cpu`` preset) and no update recomputes them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from scipy.stats import spearmanr
from tensordict import TensorDict, TensorDictBase
from torchrl.record.loggers import get_logger
from tqdm import tqdm

from fcvp_rl.algos.optim import guarded_step
from fcvp_rl.core.checkpoint import git_commit, load_checkpoint, load_state, save_checkpoint
from fcvp_rl.data.dataset import DatasetError, load_dataset, row_history
from fcvp_rl.envs.keys import PAST_ACTIONS_KEY
from fcvp_rl.models.force_model import ForceDynamicsModel, ForceModelConfig
from fcvp_rl.models.nets import compact
from fcvp_rl.models.policies import CLOUD_KEYS

VAL_BODIES: tuple[int, ...] = tuple(range(30, 36))
"""Training bodies whose rows validate (early stopping), never train."""

_TARGET = ("next", "force")
_READ = (*CLOUD_KEYS, "force_history", "force", "action", PAST_ACTIONS_KEY, _TARGET)
_DATA_META = ("policy", "policy_sha256", "p", "sample", "trajectories", "steps", "force_key",
              "history", "training_cost")  # fmt: skip
"""What a checkpoint records of its training data's ``meta.json`` (and the physics name)."""


@dataclass(frozen=True)
class ForceTrainConfig:
    """Budgets and rates of :func:`train_force_model`.

    Args:
        epochs: most passes over the training rows.
        batch_size: rows per minibatch.
        lr: Adam learning rate.
        grad_clip: gradient norm clip.
        patience: epochs without a better validation L1 before stopping.
        updates_per_epoch: minibatches per epoch; 0 is one pass over the training rows
            (all of them, also when a subset of them trains).
        eval_batch_size: rows per forward pass when scoring.
        cache_geometry: compute the encoder's geometry once per row before training.
        logger: TorchRL logger backend (``csv``, ``tensorboard``, ``wandb``) or ``""``.
        seed: seed of the model's initialisation and the minibatch order.

    Examples:
        >>> ForceTrainConfig(epochs=3).patience
        5
    """

    epochs: int = 50
    batch_size: int = 64
    lr: float = 3e-4
    grad_clip: float = 1.0
    patience: int = 5
    updates_per_epoch: int = 0
    eval_batch_size: int = 256
    cache_geometry: bool = True
    logger: str = "csv"
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "patience", "eval_batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")


def split_rows(
    data: TensorDictBase, val_bodies: Sequence[int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Row indices of the training and validation bodies.

    Args:
        data: transitions with a ``body`` column.
        val_bodies: bodies whose rows validate.

    Returns:
        ``(train_rows, val_rows)``, long, ascending.

    Raises:
        DatasetError: when either side is empty.

    Examples:
        >>> from tensordict import TensorDict
        >>> td = TensorDict({"body": torch.tensor([[0], [30], [1], [31]])}, batch_size=[4])
        >>> split_rows(td, [30, 31])
        (tensor([0, 2]), tensor([1, 3]))
    """
    body = data["body"].reshape(-1)
    is_val = torch.isin(body, torch.tensor(list(val_bodies), dtype=body.dtype))
    train, val = torch.nonzero(~is_val).flatten(), torch.nonzero(is_val).flatten()
    if not len(train) or not len(val):
        raise DatasetError(
            f"need rows of training and of validation bodies: the dataset has bodies "
            f"{body.unique().tolist()}, val_bodies are {list(val_bodies)}"
        )
    return train, val


def first_trajectories(data: TensorDictBase, rows: torch.Tensor, per_region: int) -> torch.Tensor:
    """The rows of ``rows`` that belong to the first ``per_region`` trajectories of each
    region (in the dataset's order), so that a larger count keeps a smaller one's rows.

    Args:
        data: transitions with ``episode`` and ``region`` columns.
        rows: candidate row indices, ascending.
        per_region: trajectories per region, ``>= 1``.

    Examples:
        >>> from tensordict import TensorDict
        >>> td = TensorDict({"episode": torch.tensor([[0], [0], [1], [2], [3]]),
        ...                  "region": torch.tensor([[0], [0], [1], [0], [1]])}, batch_size=[5])
        >>> first_trajectories(td, torch.arange(5), 1)
        tensor([0, 1, 2])
    """
    if per_region < 1:
        raise ValueError(f"trajectories_per_region must be >= 1, got {per_region}")
    episode = data["episode"].reshape(-1)[rows]
    region = data["region"].reshape(-1)[rows]
    keep = torch.zeros(len(rows), dtype=torch.bool)
    for r in region.unique():
        at = region == r
        first = episode[at].unique_consecutive()[:per_region]
        keep |= at & torch.isin(episode, first)
    return rows[keep]


def lookahead_targets(data: TensorDictBase, horizon: int) -> torch.Tensor:
    """The training target of every row: the maximum of ``f_{t+1} .. f_{t+H}``.

    Row ``t``'s ``("next", "force")`` is ``f_{t+1}``, so the target is the maximum of that
    column over the rows ``t .. t+H-1`` that are the same trajectory's next steps (same
    ``episode``, consecutive ``step``): a trajectory's last rows take the maximum of what
    is left of it. ``H = 1`` is the column itself.

    Args:
        data: transitions ordered by trajectory, then step (as ``fcvp-rl collect`` writes).
        horizon: ``H >= 1``.

    Returns:
        ``(T,)`` float, newtons.

    Examples:
        >>> from tensordict import TensorDict
        >>> td = TensorDict({("next", "force"): torch.tensor([[1.0], [3.0], [2.0], [5.0]]),
        ...                  "episode": torch.tensor([[0], [0], [0], [1]]),
        ...                  "step": torch.tensor([[0], [1], [2], [0]])}, batch_size=[4])
        >>> lookahead_targets(td, 2)
        tensor([3., 3., 2., 5.])
    """
    if horizon < 1:
        raise ValueError(f"lookahead must be >= 1, got {horizon}")
    nxt = data[_TARGET].reshape(-1)
    episode, step = data["episode"].reshape(-1), data["step"].reshape(-1)
    target = nxt.clone()
    for k in range(1, horizon):
        # row i + k is step t + k of row i's trajectory
        ahead = (episode[k:] == episode[:-k]) & (step[k:] == step[:-k] + k)
        target[:-k] = torch.where(ahead, torch.maximum(target[:-k], nxt[k:]), target[:-k])
    return target


def _rows(data: TensorDictBase, index: torch.Tensor) -> TensorDictBase:
    """The columns a model reads, for ``index`` (reads only those rows of a memmap)."""
    return data.select(*_READ, strict=False)[index]


def row_geometry(model: ForceDynamicsModel, data: TensorDictBase, batch_size: int) -> TensorDict:
    """The encoder geometry of every row, batch ``[T]``, indices as int16."""
    parts = []
    for start in range(0, data.batch_size[0], batch_size):
        rows = data[start : start + batch_size]
        geo = model.geometry(rows["pointcloud"], rows["point_class"], rows["point_mask"])
        parts.append(compact(geo))
    return torch.cat(parts)


def _members(model, rows: TensorDictBase, geometry: TensorDictBase | None) -> torch.Tensor:
    """Every head's prediction for each row's executed action: ``(E, B)``."""
    latent = model.encode(rows["pointcloud"], rows["point_class"], rows["point_mask"], geometry)
    past = rows.get(PAST_ACTIONS_KEY) if model.config.past_actions else None
    action = rows["action"].unsqueeze(1)
    return model.members(latent, rows["force_history"], action, past, rows["force"]).squeeze(-1)


@torch.no_grad()
def predictions(
    model: ForceDynamicsModel,
    data: TensorDictBase,
    index: torch.Tensor,
    batch_size: int = 256,
    geometry: TensorDictBase | None = None,
) -> torch.Tensor:
    """The model's prediction (the ensemble mean) for each row of ``index``: ``(len,)``, N.

    Args:
        model: the model (put in eval mode here).
        data: transitions.
        index: rows to score.
        batch_size: rows per forward pass.
        geometry: :func:`row_geometry` of ``data``, or None to compute it per batch.
    """
    model.eval()
    parts = []
    for start in range(0, len(index), batch_size):
        idx = index[start : start + batch_size]
        rows = _rows(data, idx)
        parts.append(_members(model, rows, None if geometry is None else geometry[idx]).mean(0))
    return torch.cat(parts)


def l1_error(
    model: ForceDynamicsModel,
    data: TensorDictBase,
    index: torch.Tensor,
    batch_size: int = 256,
    geometry: TensorDictBase | None = None,
    target: torch.Tensor | None = None,
) -> float:
    """Mean ``|predicted - target|`` over the rows ``index`` (:func:`predictions`, whose
    arguments these are), N; ``target``: ``(T,)`` every row's (:func:`lookahead_targets`),
    or None for ``f_{t+1}``."""
    if target is None:
        target = data[_TARGET].reshape(-1)
    pred = predictions(model, data, index, batch_size, geometry)
    return float((pred - target[index]).abs().mean())


def row_scores(
    predicted: torch.Tensor, target: torch.Tensor, current: torch.Tensor, tau: float
) -> dict[str, dict[str, float]]:
    """What logged rows can say of a model's use as a filter, beside persistence.

    Each row has one action, the executed one, so the per-state ranking of candidates
    that decides FCVP's choice needs the simulator (``fcvp-rl diagnose``); rows give the
    feasibility calls at ``tau`` and the rank correlation across rows.

    Args:
        predicted: ``(S,)`` the model's predictions.
        target: ``(S,)`` the truth (the model's target).
        current: ``(S,)`` ``f_t``, persistence's prediction.
        tau: the feasibility threshold, N.

    Returns:
        Per predictor (``model``, ``persistence``): ``l1``, ``precision`` and ``recall``
        of "feasible" (``<= tau``; NaN when nothing is predicted or truly feasible),
        ``spearman`` (across the rows) and ``rows``.

    Examples:
        >>> t = torch.tensor([1.0, 4.0, 8.0, 2.0])
        >>> s = row_scores(t.clone(), t, torch.tensor([1.0, 9.0, 3.0, 2.0]), tau=5.0)
        >>> s["model"]["recall"], s["persistence"]["recall"], s["persistence"]["precision"]
        (1.0, 0.6666666666666666, 0.6666666666666666)
    """

    truth_ok = target <= tau
    out = {}
    for name, pred in (("model", predicted), ("persistence", current)):
        ok = pred <= tau
        both = float((ok & truth_ok).sum())
        out[name] = {
            "l1": float((pred - target).abs().mean()),
            "precision": both / float(ok.sum()) if ok.any() else math.nan,
            "recall": both / float(truth_ok.sum()) if truth_ok.any() else math.nan,
            "spearman": float(spearmanr(pred.numpy(), target.numpy()).statistic),
            "rows": len(target),
        }
    return out


def reference_l1(
    data: TensorDictBase,
    index: torch.Tensor,
    mean: float,
    target: torch.Tensor | None = None,
    clip: float | None = None,
) -> dict[str, float]:
    """L1 errors of two yardsticks: ``f_t`` itself (persistence, ``min(f_t, clip)`` for a
    clipped target) and a constant ``mean``, against ``target`` (``(T,)``, every row's;
    None for ``f_{t+1}``)."""
    target = (data[_TARGET].reshape(-1) if target is None else target)[index]
    return {
        "persistence": float((persistence(data, index, clip) - target).abs().mean()),
        "train_mean": float((target - mean).abs().mean()),
    }


def persistence(data: TensorDictBase, index: torch.Tensor, clip: float | None) -> torch.Tensor:
    """The yardstick's prediction ``f_t`` for the rows ``index``, clipped as the target."""
    current = data["force"][index].reshape(-1)
    return current if clip is None else current.clamp_max(clip)


def model_targets(data: TensorDictBase, config: ForceModelConfig) -> torch.Tensor:
    """Every row's target as ``config`` trains on it: :func:`lookahead_targets`, clipped at
    ``config.target_clip``."""
    target = lookahead_targets(data, config.lookahead)
    return target if config.target_clip is None else target.clamp_max(config.target_clip)


def _normalization(
    model: ForceDynamicsModel, data: TensorDictBase, rows: torch.Tensor, target: torch.Tensor
):
    """The force-history scale and the regression target's offset and scale, train rows."""
    history = data["force_history"][rows]
    target = target[rows]
    if model.config.target == "delta":
        target = target - model.current_force(history, data["force"][rows])
    return (max(float(history.std()), 1e-3), float(target.mean()),
            max(float(target.std()), 1e-3))  # fmt: skip


def _fitted(
    config: ForceModelConfig, data: TensorDictBase, meta: dict[str, Any], path: str | Path
) -> TensorDictBase:
    """The dataset as the model reads it: its ``force_history`` rebuilt at the model's
    length when the data's differs (:func:`~fcvp_rl.data.dataset.row_history`).

    Raises:
        DatasetError: the data's constrained force is not the model's.
    """
    if meta["force_key"] != config.force_key:
        raise DatasetError(f"the model's force_key is {config.force_key!r} but the "
                           f"dataset {path} has {meta['force_key']!r}")  # fmt: skip
    if meta["history"] == config.history:
        return data
    fitted = data.exclude("force_history")  # the memmap's other columns, not copied
    fitted.set("force_history", row_history(data, config.history))
    return fitted


def train_force_model(
    cfg: ForceTrainConfig,
    model_config: ForceModelConfig,
    data_path: str | Path,
    out_dir: str | Path,
    *,
    val_bodies: Sequence[int] = VAL_BODIES,
    heldout_path: str | Path | None = None,
    trajectories_per_region: int | None = None,
    init_from: str | Path | None = None,
    resume: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Fits a :class:`~fcvp_rl.models.force_model.ForceDynamicsModel` (see the module docstring).

    Args:
        cfg: budgets and rates.
        model_config: the model to build; its ``force_key`` must match the dataset's
            (a ``history`` other than the data's is rebuilt from the rows' readings).
        data_path: a dataset folder (``fcvp-rl collect``) of training bodies.
        out_dir: where ``last.pt``, ``best.pt``, ``force_model.pt`` and the logs go.
        val_bodies: bodies of the dataset whose rows validate.
        heldout_path: a dataset of held-out bodies, scored at the end only.
        trajectories_per_region: train on the first this many training trajectories of
            each region only (:func:`first_trajectories`: nested subsets, for learning
            curves in sim-B data); the validation rows stay all, and an epoch keeps
            the minibatches of a pass over all training rows. ``None``: all.
        init_from: a force model checkpoint of the same configuration to start from (its
            weights and its normalisation): fine-tuning a model of one domain on a few
            trajectories of another. ``None``: a fresh model.
        resume: continue from ``out_dir/last.pt``.
        progress: show a tqdm bar.

    Returns:
        ``lookahead`` (``H`` of the targets), ``epochs`` (run), ``updates``,
        ``stopped_early``, ``best_epoch``, ``l1`` (N: ``train``, ``val``, ``heldout`` when
        given), ``reference_l1`` (the yardsticks per split), ``scores`` per split
        (:func:`row_scores` at the data's ``tau``, which ``tau`` holds; empty when the
        data's meta has none), ``rows`` per split,
        ``wall_s`` and the checkpoint paths.

    Raises:
        fcvp_rl.data.dataset.DatasetError: a bad dataset, or one that does not fit the model.
        fcvp_rl.core.checkpoint.CheckpointError: ``resume`` without a usable ``last.pt``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data, meta = load_dataset(data_path)
    data = _fitted(model_config, data, meta, data_path)
    train_rows, val_rows = split_rows(data, val_bodies)
    per_epoch = cfg.updates_per_epoch or math.ceil(len(train_rows) / cfg.batch_size)
    if trajectories_per_region is not None:
        train_rows = first_trajectories(data, train_rows, trajectories_per_region)
    target = model_targets(data, model_config)
    torch.manual_seed(cfg.seed)
    model = ForceDynamicsModel(model_config)
    model.set_normalization(*_normalization(model, data, train_rows, target))
    if init_from is not None:  # fine-tuned: the first domain's weights and scales
        load_state(model, load_checkpoint(init_from, "force_model")["state"]["model"], init_from)
    optim = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    gen = torch.Generator().manual_seed(cfg.seed)
    config = {
        "model": model_config.to_dict(),
        "train": asdict(cfg),
        "data": str(data_path),
        "val_bodies": list(val_bodies),
        "trajectories_per_region": trajectories_per_region,
        "init_from": None if init_from is None else str(init_from),
        "data_meta": {k: meta.get(k) for k in _DATA_META},
    }
    config["data_meta"]["physics"] = meta.get("physics", {}).get("name")
    if trajectories_per_region is not None:  # the sim-B trajectories this model saw
        used = torch.cat([train_rows, val_rows])
        config["data_meta"]["trajectories"] = len(data["episode"].reshape(-1)[used].unique())
        config["data_meta"]["steps"] = int(used.numel())
        config["data_meta"]["training_cost"] = None  # the collection's is of every trajectory
    state = {"epoch": 0, "updates": 0, "best_val_l1": math.inf, "best_epoch": 0,
             "bad_epochs": 0, "wall_s": 0.0, "history": []}  # fmt: skip
    if resume:
        ckpt = load_checkpoint(out / "last.pt", "force_model")
        load_state(model, ckpt["state"]["model"], out / "last.pt")
        optim.load_state_dict(ckpt["state"]["optim"])
        gen.set_state(ckpt["state"]["generator"])
        state = {k: ckpt["meta"][k] for k in state}
    geometry = row_geometry(model, data, cfg.eval_batch_size) if cfg.cache_geometry else None
    logger = None
    if cfg.logger:
        logger = get_logger(cfg.logger, logger_name=str(out), experiment_name="force_model")
    clock, commit = time.perf_counter(), git_commit()  # the code that runs, not a later HEAD

    def checkpoint(name: str, **extra) -> Path:
        meta_out = {**state, "commit": commit, "wall_s": state["wall_s"] + time.perf_counter()
                    - clock, **extra}  # fmt: skip
        tensors = {"model": model.state_dict()}
        if name == "last":
            tensors.update(optim=optim.state_dict(), generator=gen.get_state())
        return save_checkpoint(out / f"{name}.pt", "force_model", config, tensors, meta_out)

    bar = tqdm(range(state["epoch"], cfg.epochs), desc="force model", disable=not progress,
               initial=state["epoch"], total=cfg.epochs)  # fmt: skip
    for epoch in bar:
        if state["bad_epochs"] >= cfg.patience:
            break
        model.train()
        # enough shuffled passes over the training rows for this epoch's minibatches
        passes = math.ceil(per_epoch * cfg.batch_size / len(train_rows))
        order = torch.cat([train_rows[torch.randperm(len(train_rows), generator=gen)]
                           for _ in range(passes)])  # fmt: skip
        losses = []
        for u in range(per_epoch):
            idx = order[u * cfg.batch_size : (u + 1) * cfg.batch_size]
            rows = _rows(data, idx)
            pred = _members(model, rows, None if geometry is None else geometry[idx])
            error = (pred - target[idx].reshape(1, -1)) / model.target_scale
            loss = error.square().mean()
            losses.append(guarded_step(optim, loss, model.parameters(), cfg.grad_clip,
                                       "force model", f"epoch {epoch}"))  # fmt: skip
            state["updates"] += 1
        val_l1 = l1_error(model, data, val_rows, cfg.eval_batch_size, geometry, target)
        state["epoch"] = epoch + 1
        logs = {"loss": sum(losses) / len(losses), "val_l1": val_l1}
        state["history"].append({"epoch": epoch + 1, **logs})
        if val_l1 < state["best_val_l1"]:
            state.update(best_val_l1=val_l1, best_epoch=epoch + 1, bad_epochs=0)
            checkpoint("best")
        else:
            state["bad_epochs"] += 1
        if logger is not None:
            for name, value in logs.items():
                logger.log_scalar(name, value, step=epoch + 1)
        bar.set_postfix(loss=f"{logs['loss']:.3f}", val_l1=f"{val_l1:.3f}")
        checkpoint("last")
    bar.close()
    best = load_checkpoint(out / "best.pt", "force_model")
    load_state(model, best["state"]["model"], out / "best.pt")
    mean = float(target[train_rows].mean())
    splits = {"train": (data, train_rows, geometry, target),
              "val": (data, val_rows, geometry, target)}  # fmt: skip
    if heldout_path is not None:
        held, held_meta = load_dataset(heldout_path)
        held = _fitted(model_config, held, held_meta, heldout_path)
        held_target = model_targets(held, model_config)
        splits["heldout"] = (held, torch.arange(held.batch_size[0]), None, held_target)
    predicted = {k: predictions(model, d, i, cfg.eval_batch_size, g)
                 for k, (d, i, g, _) in splits.items()}  # fmt: skip
    l1 = {k: float((predicted[k] - y[i]).abs().mean()) for k, (_, i, _, y) in splits.items()}
    clip = model_config.target_clip
    reference = {k: reference_l1(d, i, mean, y, clip) for k, (d, i, _, y) in splits.items()}
    rows = {k: len(i) for k, (_, i, _, _) in splits.items()}
    tau = meta.get("env_options", {}).get("tau")
    scored = {}
    if tau is not None:  # the data's threshold, as the filter will use it
        scored = {k: row_scores(predicted[k], y[i], persistence(d, i, clip), float(tau))
                  for k, (d, i, _, y) in splits.items()}  # fmt: skip
    final = checkpoint("force_model", l1=l1, reference_l1=reference, rows=rows, scores=scored,
                       stopped_early=state["bad_epochs"] >= cfg.patience)  # fmt: skip
    return {
        "lookahead": model_config.lookahead,
        "epochs": state["epoch"],
        "updates": state["updates"],
        "stopped_early": state["bad_epochs"] >= cfg.patience,
        "best_epoch": state["best_epoch"],
        "l1": l1,
        "reference_l1": reference,
        "scores": scored,
        "tau": tau,
        "rows": rows,
        "wall_s": state["wall_s"] + time.perf_counter() - clock,
        "last": str(out / "last.pt"),
        "best": str(out / "best.pt"),
        "force_model": str(final),
    }


__all__ = [
    "VAL_BODIES",
    "ForceTrainConfig",
    "first_trajectories",
    "l1_error",
    "lookahead_targets",
    "model_targets",
    "persistence",
    "predictions",
    "reference_l1",
    "row_geometry",
    "row_scores",
    "split_rows",
    "train_force_model",
]
