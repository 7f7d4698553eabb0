"""Generated cards for published training runs: ``card.md``'s numbers from the run's files.

:func:`head_card` renders what a published head run (``fcvp-rl train ... publish=<folder>``)
measured, from its ``train.json``, its validation logs (``logs/<stage>/logs/scalars/
eval/*.csv``) and the meta of its ``policy.pt``: the command, commit and wall time, each
stage's validation table and the shipped checkpoint. :func:`force_model_card` renders a
published ``fcvp-rl train-force-model`` run from its ``train.json``: the L1 errors against
persistence and the training mean per split. :func:`train_card` picks the one for a
folder and :func:`write_train_card` writes it above the card's hand-written discussion
(after :data:`fcvp_rl.reporting.files.DISCUSSION`), which it keeps.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from fcvp_rl.models.force_model import ForceModelConfig
from fcvp_rl.reporting.cards import folder_card
from fcvp_rl.reporting.folder_data import head_log_path, read_scalars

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





__all__ = ["STAGES", "force_model_card", "head_card", "train_card"]
