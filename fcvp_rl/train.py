"""``fcvp-rl train`` and ``fcvp-rl train-force-model``: train a method, or the force model.

``fcvp-rl train method=<name>`` (``configs/train.yaml``) calls the registered method's
own trainer, :meth:`~fcvp_rl.baselines.Method.train`, with the composed config (the
method's yaml, with its ``budgets`` per scale, is ``cfg.method``) and hydra's run
folder: ``vision_only`` (DAgger, then SAC, in sim A) and the three sim-B RL heads
(:mod:`fcvp_rl.baselines.sim_b_heads`). A method without a trainer (FCVP, Force Only,
Vision Random) is an error that names the parts it uses.

``fcvp-rl train-force-model data=<folder>`` (``configs/force_model.yaml``): the force
dynamics model, a part that FCVP and Force Only use, on a dataset written by ``fcvp-rl
collect`` (sim B, training bodies), validated on the dataset's rows of ``val_bodies``
(early stopping), optionally scored on a held-out-bodies dataset (``heldout_data=``,
reporting only). Writes ``force_model.pt`` and the trainer's ``force_model/`` folder.

Both write ``train.json`` (command, commit, wall time, config, the trainer's summary) to
the run folder; ``publish=<folder>`` copies the trained file, ``train.json`` and the
CSV logs there.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from fcvp_rl.checkpoint import git_commit


def run(cfg: DictConfig) -> None:
    """The ``fcvp-rl train`` app."""
    from fcvp_rl.baselines import PART_OPTIONS, get_method, load_plugins

    load_plugins(list(cfg.plugins))
    cls = get_method(cfg.method.name)
    if not cls.has_trainer():
        parts = ", ".join(cls.training.uses) or "none"
        raise ValueError(
            f"method {cls.name!r} trains nothing of its own (it uses: {parts}); train its parts:"
            f" fcvp-rl train method=vision_only env=sim_a; fcvp-rl train-force-model data=..."
            f" (its options {sorted(PART_OPTIONS.values())} take their files)"
        )
    _train(cfg, "fcvp-rl train", cls.name, cls.train)


def run_force_model(cfg: DictConfig) -> None:
    """The ``fcvp-rl train-force-model`` app."""
    _train(cfg, "fcvp-rl train-force-model", "force_model", train_force_model_part)


def train_force_model_part(cfg: DictConfig, out: Path) -> dict[str, Any]:
    """The force dynamics model on ``cfg.data``; returns the trainer's summary."""
    from fcvp_rl.algos.force_regression import ForceTrainConfig, train_force_model
    from fcvp_rl.baselines.registry import scale_budget
    from fcvp_rl.models.force_model import ForceModelConfig
    from fcvp_rl.schemas import structured

    if cfg.data is None:
        raise ValueError("train-force-model needs data=<a dataset folder from fcvp-rl collect>")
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
        resume=bool(cfg.resume),
        progress=bool(cfg.progress),
    )
    shutil.copyfile(summary["force_model"], out / "force_model.pt")
    summary["artifact"] = str(out / "force_model.pt")
    l1 = ", ".join(f"{k} {v:.4f}" for k, v in summary["l1"].items())
    print(f"force model (lookahead H = {summary['lookahead']}) L1 error (N): {l1}")
    return summary


def _train(
    cfg: DictConfig, command: str, name: str, trainer: Callable[[DictConfig, Path], dict]
) -> None:
    """Runs ``trainer(cfg, run folder)``, writes ``train.json`` and publishes."""
    from hydra.core.hydra_config import HydraConfig

    out = Path(HydraConfig.get().runtime.output_dir)
    start, commit = time.perf_counter(), git_commit()  # the code that runs, not a later HEAD
    summary = trainer(cfg, out)
    card = {
        "method": name,
        "command": " ".join([command, *sys.argv[1:]]),
        "commit": commit,
        "wall_s": time.perf_counter() - start,
        "seed": int(cfg.seed),
        "config": OmegaConf.to_container(cfg, resolve=True),
        "result": summary,
    }
    (out / "train.json").write_text(json.dumps(card, indent=2, default=str))
    print(f"trained {name} in {card['wall_s']:.0f} s: {summary['artifact']}")
    if cfg.publish:
        publish(out, Path(cfg.publish), Path(summary["artifact"]))


def publish(run: Path, folder: Path, artifact: Path) -> None:
    """Copies what a results card needs from a run folder: the trained model (``artifact``:
    ``policy.pt``, ``force_model.pt``), ``train.json`` and the CSV logs (not the replay
    buffers)."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(artifact, folder / artifact.name)
    shutil.copyfile(run / "train.json", folder / "train.json")
    for log in run.rglob("*.csv"):
        target = folder / "logs" / log.relative_to(run)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(log, target)
    print(f"published to {folder}")
