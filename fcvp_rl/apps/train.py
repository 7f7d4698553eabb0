"""``fcvp-rl train`` and ``fcvp-rl train-force-model``: train a method, or the force model.

``fcvp-rl train method=<name>`` (``configs/train.yaml``) calls the registered method's
own trainer, :meth:`~fcvp_rl.baselines.Method.train`, with the composed config (the
method's yaml, with its ``budgets`` per scale, is ``cfg.method``) and hydra's run
folder: ``vision_only`` (DAgger, then SAC, in sim A) and the three sim-B RL heads
(:mod:`fcvp_rl.training.heads`). A method without a trainer (FCVP, Force Only,
Vision Random) is an error that names the parts it uses.

``fcvp-rl train-force-model data=<folder>`` (``configs/force_model.yaml``): the force
dynamics model (:func:`~fcvp_rl.training.force_model.train_force_model_part`).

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

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from fcvp_rl.baselines import PART_OPTIONS, get_method, load_plugins
from fcvp_rl.core.checkpoint import git_commit
from fcvp_rl.training.force_model import train_force_model_part


def run(cfg: DictConfig) -> None:
    """The ``fcvp-rl train`` app."""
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



def _train(
    cfg: DictConfig, command: str, name: str, trainer: Callable[[DictConfig, Path], dict]
) -> None:
    """Runs ``trainer(cfg, run folder)``, writes ``train.json`` and publishes."""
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
