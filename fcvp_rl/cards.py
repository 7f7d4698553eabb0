"""Generated cards for published training runs: ``card.md``'s numbers from the run's files.

:func:`head_card` renders what a published head run (``fcvp-rl train ... publish=<folder>``)
measured, from its ``train.json``, its validation logs (``logs/<stage>/logs/scalars/
eval/*.csv``) and the meta of its ``policy.pt``: the command, commit and wall time, each
stage's validation table and the shipped checkpoint. :func:`force_model_card` renders a
published ``fcvp-rl train-force-model`` run from its ``train.json``: the L1 errors against
persistence and the training mean per split. :func:`train_card` picks the one for a
folder and :func:`write_train_card` writes it above the card's hand-written discussion
(after :data:`fcvp_rl.report.DISCUSSION`), which it keeps.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from fcvp_rl.prose import head_log_path, read_scalars
from fcvp_rl.report import COST_COLUMNS, card_markdown, write_generated, write_readme_tables

STAGES = {"pretrain": "sim A", "finetune": "sim B"}
"""A head run's stages, in order, and the sim each trains in."""

SCORES = ("dressed_ratio", "force_violation", "stop_rate", "score")
"""The validation logs a stage writes, one CSV each (``frames,value`` rows)."""


def _log(folder: Path, stage: str, name: str, kind: str = "eval") -> dict[int, float]:
    path = head_log_path(folder, stage, kind, name)
    return read_scalars(path) if path.is_file() else {}


def head_card(folder: str | Path) -> str:
    """The generated part of a published head run's ``card.md``.

    Args:
        folder: what ``publish=`` wrote: ``train.json``, ``policy.pt`` and ``logs/``.

    Returns:
        Markdown: the title, the command, commit, wall time and seed, one validation
        table per stage, and the shipped checkpoint's frames and sim-B episodes.
    """
    folder = Path(folder)
    run = json.loads((folder / "train.json").read_text())
    meta = torch.load(folder / "policy.pt", map_location="cpu", weights_only=True)["meta"]
    lines = [
        f"# {run['method']}, cpu scale: a head over the frozen vision policy",
        "",
        *_command_lines(run["command"]),
        f"- **Code**: commit `{run['commit']}` (taken when the process started); "
        f"{run['wall_s'] / 60:.0f} min in all; seed {run['seed']}; training bodies only.",
        f"- **Validation**: tau = {run['config']['env']['tau']} N, the stage's env, episodes "
        "ending at the safety stop; score = dressed ratio - violation / tau.",
        "",
    ]
    for stage, sim in STAGES.items():
        result = run["result"].get(stage)
        if result is None:
            continue
        logs = {name: _log(folder, stage, name) for name in SCORES}
        best = max(logs["score"], key=logs["score"].get)
        multiplier = _log(folder, stage, "lagrange", "train")  # SAC-Lagrangian's, if any
        extra = " multiplier |" if multiplier else ""
        lines += [
            f"## {stage} ({sim})",
            "",
            f"{result['frames']} frames, {result['updates']} updates, {result['episodes']} "
            f"episodes begun, {result['wall_s'] / 60:.0f} min, "
            + (
                f"stopped: {result['stop_reason']} (the convergence rule of docs/training.md)"
                if "stop_reason" in result
                else f"stopped early: {result['stopped_early']}"
            )
            + f". Validation (training bodies, {sim}):",
            "",
            "| frames | dressed ratio | avg force violation (N) | safety stop | score |" + extra,
            "|---|---|---|---|---|" + "---|" * bool(multiplier),
        ]
        for frames in sorted(logs["score"]):
            ratio, violation, stop, score = (logs[name][frames] for name in SCORES)
            mark = " (best)" if frames == best else ""
            row = f"| {frames} | {ratio:.3f} | {violation:.3f} | {stop:.0%} | {score:.3f}{mark} |"
            if multiplier:  # the multiplier at the last update before this validation
                row += f" {multiplier[max(f for f in multiplier if f <= frames)]:.1f} |"
            lines.append(row)
        cost = result.get("training_cost")
        if cost:  # what the stage's training episodes cost the person
            lines += ["", f"Training-time cost in {sim} (every collected step): summed "
                      f"violation {cost['violation_sum']:.1f} N, {cost['limit_passes']} steps "
                      f"past the safety limit, peak force {cost['peak_force']:.1f} N."]  # fmt: skip
        if multiplier:
            top, last = max(multiplier, key=multiplier.get), multiplier[max(multiplier)]
            lines += ["", f"The Lagrange multiplier peaked at {multiplier[top]:.1f} at {top} "
                      f"frames ({last:.1f} at the last update)."]  # fmt: skip
        lines.append("")
    lines += [
        "## The shipped head",
        "",
        f"`policy.pt` is the last stage's best checkpoint: {meta['frames']} frames, "
        f"{meta['episodes']} episodes begun by then in that stage's sim (the paper's "
        "table: ~8000 sim-B trajectories per region).",
        "",
    ]
    return "\n".join(lines)


def _command_lines(command: str) -> list[str]:
    """A card's ``## Command`` section: the command that made the run, as run."""
    return ["## Command", "", "```bash", command, "```", ""]


def force_model_card(folder: str | Path) -> str:
    """The generated part of a published force model run's ``card.md``: the command,
    commit, wall time, data and lookahead, and the L1 errors (N) per split against the
    yardsticks the trainer scored (persistence, the training rows' mean), all against the
    model's own target (``max f_{t+1..t+H}``), and the feasibility calls at the data's tau
    (:func:`~fcvp_rl.algos.force_regression.row_scores`) where the run scored them."""
    from fcvp_rl.models.force_model import ForceModelConfig

    run = json.loads((Path(folder) / "train.json").read_text())
    result, config = run["result"], run["config"]
    model, default = ForceModelConfig.from_dict(config["model"]), ForceModelConfig().to_dict()
    changed = [f"{k} {v}" for k, v in model.to_dict().items()
               if k != "lookahead" and v != default[k]]  # fmt: skip
    sim_only = " (simulator-only input)" if model.constrained_input else ""
    held = config.get("heldout_data")
    lines = [
        f"# force model, {config['scale']['name']} scale, lookahead H = {result['lookahead']}"
        + "".join(f", {c}" for c in changed)
        + sim_only,
        "",
        *_command_lines(run["command"]),
        f"- **Code**: commit `{run['commit']}` (taken when the process started); this "
        f"process {run['wall_s'] / 60:.0f} min, the trainer {result['wall_s'] / 60:.0f} min "
        f"in all (over resumes); seed {run['seed']}.",
        f"- **Data**: `{config['data']}`, sim B, training bodies; validation rows: bodies "
        f"{config['val_bodies']} (early stopping); "
        + (
            f"held-out bodies: `{held}`, scored at the end only."
            if held
            else "held-out bodies not used."
        ),  # fmt: skip
        f"- **Training**: {result['epochs']} epochs, {result['updates']} updates, best epoch "
        f"{result['best_epoch']}, stopped early: {result['stopped_early']}; rows "
        + ", ".join(f"{split} {n}" for split, n in result["rows"].items())
        + ".",
        "",
        "| split | model L1 (N) | persistence L1 (N) | training mean L1 (N) | model / persistence"
        " |",
        "|---|---|---|---|---|",
    ]
    for split, l1 in result["l1"].items():
        ref = result["reference_l1"].get(split, {})
        persistence, mean = ref.get("persistence"), ref.get("train_mean")
        ratio = "-" if persistence is None else f"{l1 / persistence:.2f}x"
        cells = ["-" if v is None else f"{v:.3f}" for v in (persistence, mean)]
        lines.append(f"| {split} | {l1:.3f} | {cells[0]} | {cells[1]} | {ratio} |")
    if result.get("scores"):
        lines += [
            "",
            f"As a filter's input, on the logged rows (the executed action only; the ranking of "
            f"one state's candidates needs `fcvp-rl diagnose`): feasible means at most tau = "
            f"{result['tau']} N.",
            "",
            "| split | predictor | precision | recall | Spearman (rows) |",
            "|---|---|---|---|---|",
        ]
        for split, by_predictor in result["scores"].items():
            for name, sc in by_predictor.items():
                cells = [f"{sc[k]:.3f}" for k in ("precision", "recall", "spearman")]
                lines.append(f"| {split} | {name} | " + " | ".join(cells) + " |")
    return "\n".join([*lines, ""])


def train_card(folder: str | Path) -> str:
    """The generated card of a published training run: :func:`force_model_card` for
    ``fcvp-rl train-force-model``'s, :func:`head_card` for a head's (its stages in
    :data:`STAGES`), else :func:`folder_card`."""
    run = json.loads((Path(folder) / "train.json").read_text())
    if run["method"] == "force_model":
        return force_model_card(folder)
    if any(stage in run.get("result", {}) for stage in STAGES):
        return head_card(folder)
    return folder_card(folder)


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


def card_markdown_for(folder: str | Path) -> str:
    """The generated part of any card: by what the folder holds, a training run's
    (:func:`train_card`), a head's training seeds (:func:`seeds_card`), a figure's or
    study's (:func:`fcvp_rl.report.card_markdown`), a force model's diagnostics
    (:func:`fcvp_rl.diagnose.card_markdown`), an action-gap folder's
    (:func:`fcvp_rl.reach.card_markdown`), else :func:`folder_card`."""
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
        from fcvp_rl.diagnose import card_markdown as diagnose_card  # torch and the env

        return diagnose_card(metrics)
    if metrics.get("reach"):
        from fcvp_rl.reach import card_markdown as reach_card  # torch and the heads

        return reach_card(metrics)
    if "methods" in metrics:
        return card_markdown(metrics)
    return folder_card(folder)


def write_train_card(folder: str | Path) -> Path:
    """Rewrites a training run's ``card.md`` (:func:`train_card`, then its rendered
    discussion template)."""
    return write_generated(Path(folder) / "card.md", train_card(folder))


def run_card(cfg) -> Path:
    """``fcvp-rl card folder=<folder> [readme=README.md]``: rewrites any card
    (:func:`card_markdown_for`, then the folder's rendered discussion template), and
    the README's blocks for the folder (:func:`fcvp_rl.report.write_readme_tables`)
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


__all__ = [
    "STAGES",
    "card_markdown_for",
    "folder_card",
    "force_model_card",
    "head_card",
    "run_card",
    "seed_runs",
    "seeds_card",
    "train_card",
    "write_train_card",
]
