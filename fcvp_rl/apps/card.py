"""``fcvp-rl card folder=<folder> [readme=README.md]`` (``configs/card.yaml``): rewrites any
results folder's card from its data, and the README's blocks for the folder. The one
dispatch over every kind of card: :func:`card_markdown_for`."""

from __future__ import annotations

import json
from pathlib import Path

from fcvp_rl.reporting.cards import folder_card, seed_runs, seeds_card
from fcvp_rl.reporting.diagnostics import diagnose_card, reach_card
from fcvp_rl.reporting.figure_card import card_markdown
from fcvp_rl.reporting.files import write_generated, write_readme_tables
from fcvp_rl.training.cards import train_card


def card_markdown_for(folder: str | Path) -> str:
    """The generated part of any card: by what the folder holds, a training run's
    (:func:`~fcvp_rl.training.cards.train_card`), a head's training seeds
    (:func:`~fcvp_rl.reporting.cards.seeds_card`), a figure's or study's
    (:func:`fcvp_rl.reporting.figure_card.card_markdown`), a force model's diagnostics
    (:func:`fcvp_rl.reporting.diagnostics.diagnose_card`), an action-gap folder's
    (:func:`fcvp_rl.reporting.diagnostics.reach_card`), else
    :func:`~fcvp_rl.reporting.cards.folder_card`."""
    folder = Path(folder)
    if (folder / "train.json").is_file():
        return train_card(folder)
    if seed_runs(folder):
        return seeds_card(folder)
    metrics_path = folder / "metrics.json"
    if not metrics_path.is_file():
        return folder_card(folder)
    metrics = json.loads(metrics_path.read_text())
    if "scores" in metrics:
        return diagnose_card(metrics)
    if metrics.get("reach"):
        return reach_card(metrics)
    if "methods" in metrics:
        return card_markdown(metrics)
    return folder_card(folder)



def run(cfg) -> Path:
    """``fcvp-rl card folder=<folder> [readme=README.md]``: rewrites any card
    (:func:`card_markdown_for`, then the folder's rendered discussion template), and
    the README's blocks for the folder (:func:`fcvp_rl.reporting.files.write_readme_tables`)
    when ``readme`` is given."""
    if cfg.folder is None:
        raise ValueError("give the folder: fcvp-rl card folder=<folder>")
    folder = Path(cfg.folder)
    if not folder.is_dir():
        raise ValueError(f"folder={cfg.folder}: no such folder")
    path = write_generated(folder / "card.md", card_markdown_for(folder))
    print(f"wrote {path}")
    if cfg.readme is not None:
        print(f"wrote {write_readme_tables(cfg.readme, folder)}")
    return path


__all__ = ["card_markdown_for", "run"]
