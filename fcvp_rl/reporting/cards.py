"""The cards of folders that hold no single run: a head trained with several seeds
(:func:`seeds_card`, from each seed's ``train.json`` or, while it still trains, its
committed logs) and a folder several commands wrote (:func:`folder_card`)."""

from __future__ import annotations

import json
from pathlib import Path

from fcvp_rl.reporting.figure_card import COST_COLUMNS
from fcvp_rl.reporting.folder_data import read_scalars


def seed_runs(folder: str | Path) -> list[Path]:
    """The head runs of ``folder``'s sub-folders, one per training seed, in name order
    (``s0``, ``s1``, ...): published ones (``train.json`` and ``policy.pt``) and those
    still training, of which only the fine-tuning's logs are committed
    (``<run>/logs/finetune/logs/scalars``)."""

    def is_run(p: Path) -> bool:
        done = (p / "train.json").is_file() and (p / "policy.pt").is_file()
        return done or (p / "logs" / "finetune" / "logs" / "scalars").is_dir()

    return sorted(p for p in Path(folder).iterdir() if p.is_dir() and is_run(p))


def _still_training(run: Path) -> list[str]:
    """A seed row of a run still training, from its committed logs: where it was."""
    logs = run / "logs" / "finetune" / "logs" / "scalars"

    def last(kind: str, name: str) -> float | None:
        path = logs / kind / f"{name}.csv"
        if not path.is_file():
            return None
        scalars = read_scalars(path)
        return scalars[max(scalars)] if scalars else None

    scores = (
        read_scalars(logs / "eval" / "score.csv") if (logs / "eval" / "score.csv").is_file() else {}
    )
    frames = max(read_scalars(logs / "train" / "reward.csv"), default=0)
    episodes = last("train", "episodes")
    paid = [("-" if last("cost", k) is None else f"{last('cost', k):.{d}f}")
            for _, k, d in COST_COLUMNS]  # fmt: skip
    return [f"`{run.name}`", run.name.lstrip("s"), f"still training (logs to {frames} frames)",
            str(frames), "-" if episodes is None else str(int(episodes)),
            "-" if not scores else f"{max(scores.values()):.3f}", "-", *paid]  # fmt: skip


def seeds_card(folder: str | Path) -> str:
    """The generated card of a head trained with several seeds (one published run per
    sub-folder, :func:`seed_runs`): per seed where its sim-B fine-tuning stopped and why
    (the convergence rule of ``docs/training.md``), what it consumed and what that cost,
    then the learning curves (``curves.png`` of ``fcvp-rl curves``)."""
    folder = Path(folder)
    count = len(seed_runs(folder))
    lines = [f"# `{folder.name}`: one head, {count} training seed{'s' * (count != 1)}", "",
             "Each seed's sim-B fine-tuning (its own card in its folder: the command, the "
             "validation table, the multiplier):", "",
             "| run | seed | stopped | frames | sim-B episodes begun | best validation score "
             "| wall (min) | " + " | ".join(h for h, _, _ in COST_COLUMNS) + " |",
             "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for run in seed_runs(folder):
        if not (run / "train.json").is_file():
            lines.append("| " + " | ".join(_still_training(run)) + " |")
            continue
        card = json.loads((run / "train.json").read_text())
        stage = card["result"]["finetune"]
        cost = stage.get("training_cost") or {}
        paid = [f"{cost[k]:.{d}f}" if k in cost else "-" for _, k, d in COST_COLUMNS]
        cells = [f"[`{run.name}`]({run.name}/card.md)", str(card["seed"]),
                 stage.get("stop_reason", "-"), str(stage["frames"]), str(stage["episodes"]),
                 f"{stage['best_score']:.3f}", f"{stage['wall_s'] / 60:.0f}", *paid]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    if (folder / "curves.png").is_file():
        lines += ["Validation on training bodies (the paper protocol; 95% intervals over the "
                  "validation episodes), per seed, against sim-B frames and episodes "
                  "(`curves.csv` holds the numbers):", "", "![learning curves](curves.png)",
                  ""]  # fmt: skip
    return "\n".join(lines)


def _recorded(folder: Path) -> list[tuple[str, dict]]:
    """The ``*.json`` files of ``folder`` and its sub-folders that record a command."""
    found = []
    for path in sorted([*folder.glob("*.json"), *folder.glob("*/*.json")]):
        data = json.loads(path.read_text())
        meta = data.get("meta", data) if isinstance(data, dict) else {}
        if isinstance(meta, dict) and meta.get("command"):
            found.append((path.relative_to(folder).as_posix(), meta))
    return found


def _protocols(value: object, depth: int = 5) -> set[str]:
    """The figure's protocol names (``paper``, ``robot``) among ``value``'s keys."""
    if not isinstance(value, dict) or depth == 0:
        return set()
    found = {k for k in value if k in ("paper", "robot")}
    for v in value.values():
        found |= _protocols(v, depth - 1)
    return found


def folder_card(folder: str | Path) -> str:
    """The generated part of a results folder that several commands wrote (a training
    run with its evaluations, a calibration): each recorded command with its commit, and
    for each evaluation (a ``metrics.json``) whether it used the figure's protocols
    (``paper`` and ``robot``) or an earlier one."""
    folder = Path(folder)
    lines = [f"# `{folder.name}`", "", "## What wrote this folder", ""]
    lines += [f"- `{name}`: `{meta['command']}`, commit `{meta.get('commit')}`"
              for name, meta in _recorded(folder)] or ["- no file records its command"]  # fmt: skip
    evaluations = sorted([*folder.glob("metrics.json"), *folder.glob("*/metrics.json")])
    if evaluations:
        lines += ["", "## Protocols", ""]
    for path in evaluations:
        found = _protocols(json.loads(path.read_text()))
        name = path.relative_to(folder).as_posix()
        lines.append(
            f"- `{name}`: the figure's protocols ({', '.join(f'`{p}`' for p in sorted(found))})"
            if found
            else f"- `{name}`: **an earlier protocol**, before the figure's `paper` and `robot` "
            "(`docs/evaluation.md`): its numbers stand as measured then and compare with no "
            "`results/figure_cpu/` row"
        )
    return "\n".join([*lines, ""])


__all__ = ["folder_card", "seed_runs", "seeds_card"]
