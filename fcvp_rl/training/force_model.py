"""The force dynamics model's trainer as ``fcvp-rl train-force-model data=<folder>``
(``configs/force_model.yaml``) runs it: the model, a part that FCVP and Force Only use, on
a dataset written by ``fcvp-rl collect`` (sim B, training bodies), validated on the
dataset's rows of ``val_bodies`` (early stopping), optionally scored on a held-out-bodies
dataset (``heldout_data=``, reporting only). Writes ``force_model.pt`` and the trainer's
``force_model/`` folder."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from fcvp_rl.algos.force_regression import ForceTrainConfig, train_force_model
from fcvp_rl.baselines.registry import scale_budget
from fcvp_rl.models.force_model import ForceModelConfig
from fcvp_rl.training.schemas import structured


def train_force_model_part(cfg: DictConfig, out: Path) -> dict[str, Any]:
    """The force dynamics model on ``cfg.data``; returns the trainer's summary."""
    if cfg.data is None:
        raise ValueError("train-force-model needs data=<a dataset folder from fcvp-rl collect>")
    threads = cfg.get("threads")
    if threads is not None:
        if int(threads) < 1:
            raise ValueError(f"threads must be >= 1 or null, got {threads}")
        torch.set_num_threads(int(threads))
    block = scale_budget(cfg.budgets, cfg.scale.name, "configs/force_model.yaml")
    train_cfg = structured(ForceTrainConfig, {**block, "seed": int(cfg.seed)}, "force_model")
    model = ForceModelConfig.from_dict(OmegaConf.to_container(cfg.model, resolve=True))
    summary = train_force_model(
        train_cfg,
        model,
        Path(cfg.data),
        out / "force_model",
        val_bodies=list(cfg.val_bodies),
        heldout_path=None if cfg.heldout_data is None else Path(cfg.heldout_data),
        trajectories_per_region=cfg.trajectories_per_region,
        init_from=cfg.get("init_from"),
        # as the heads' stages: resume=true on a fresh run folder starts the run
        resume=bool(cfg.resume) and (out / "force_model" / "last.pt").exists(),
        progress=bool(cfg.progress),
    )
    shutil.copyfile(summary["force_model"], out / "force_model.pt")
    summary["artifact"] = str(out / "force_model.pt")
    l1 = ", ".join(f"{k} {v:.4f}" for k, v in summary["l1"].items())
    print(f"force model (lookahead H = {summary['lookahead']}) L1 error (N): {l1}")
    return summary


__all__ = ["train_force_model_part"]
