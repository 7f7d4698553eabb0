"""How far a head's executed action strays from the vision policy's, step by step.

A sim-B head acts behind the frozen vision policy ``pi_v``: ``multimodal`` and
``multimodal_safe_rl`` replace its action, ``force_residual`` executes
``clip(a_v + residual_scale * delta, -1, 1)`` and so can never stray more than its reach
``residual_scale`` per component. Per step, this measures the gap
``max_i |a_i - a_v,i|`` between the executed action and ``pi_v``'s mode action at the same
state, over the steps before the episode's force first passes the safety limit (the
states a trainer sees: its episodes end there): the mean, and the shares of steps above
the given thresholds. Where a head that avoids a snag strays past the residual's reach in
most steps, the residual cannot act as that head does.

``python -m fcvp_rl.reach <figure run folder> <row> [<row> ...] [--regions 1] [--out DIR]``
runs the rows of a ``fcvp-rl figure`` folder (its ``config.yaml``: schedule, env options,
trained parts) on its schedule's episodes of the given regions, with its first seed, the
paper protocol (no stop), and writes ``metrics.json`` and ``card.md`` (its generated part
from ``metrics.json`` by :func:`card_markdown`; a discussion below it is kept).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf
from torchrl.envs.utils import ExplorationType, set_exploration_type

from fcvp_rl.envs.bodies import REGIONS
from fcvp_rl.rollout import schedule_env, schedule_env_options, step_slots
from fcvp_rl.transforms.vision import EXECUTED_KEY, VISION_ACTION_KEY

THRESHOLDS = (0.5, 1.0)
"""Gaps whose shares are reported: force_residual's default reach, and twice it."""


def action_gaps(
    method: Any, physics: str, episodes: Sequence, env_options: dict, seed: int = 0
) -> dict[str, torch.Tensor]:
    """Runs ``method`` (a head behind ``pi_v``) once on ``episodes``, all in one batch.

    Returns:
        ``gap`` ``(T, B)``: ``max_i |a_i - a_v,i|`` of each step's executed action;
        ``before`` ``(T, B)`` bool: the step came before the first force past the safety
        limit; ``stopped`` ``(B,)`` bool: the episode's force passed it.
    """
    options = {**env_options, "stop_at_limit": False}  # the paper protocol: no stop
    base = schedule_env(physics, episodes, len(episodes), seed, options)
    env = method.wrap_env(base)
    policy = method.make_policy(env)
    limit = base.task_config.safety_limit
    safe = torch.ones(len(episodes), dtype=torch.bool)
    gaps, before = [], []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        torch.manual_seed(seed)
        for td, _ in step_slots(env, policy, base.task_config.horizon):
            executed = td["next"].get(EXECUTED_KEY, td["action"])  # a residual's sum, or the action
            gaps.append((executed - td[VISION_ACTION_KEY]).abs().amax(-1).cpu())
            before.append(safe.clone())
            safe &= td["next", "force"].reshape(-1).cpu() <= limit
    env.close()
    return {"gap": torch.stack(gaps), "before": torch.stack(before), "stopped": ~safe}


def summarize(gaps: dict[str, torch.Tensor], thresholds: Sequence[float] = THRESHOLDS) -> dict:
    """The mean gap and the share of steps above each threshold, before the stop."""
    gap = gaps["gap"][gaps["before"]]
    return {
        "steps": int(gap.numel()),
        "episodes": int(gaps["stopped"].numel()),
        "stopped": int(gaps["stopped"].sum()),
        "mean_gap": float(gap.mean()),
        "share_above": {str(t): float((gap > t).float().mean()) for t in thresholds},
    }


def card_markdown(result: dict) -> str:
    """The card's generated part: one row per policy, from ``metrics.json``."""
    thresholds = list(next(iter(result["rows"].values()))["share_above"])
    head = "| row | episodes | passed the safety limit | steps before it | mean gap |"
    head += "".join(f" gap > {t} |" for t in thresholds)
    regions = ", ".join(result["regions"])
    lines = [
        f"# How far each head's executed action strays from pi_v's ({regions}; "
        f"{result['split']} split, seed {result['seed']})",
        "",
        f"`{result['command']}` at commit `{result['commit']}`.",
        "",
        "Per step before the episode's force first passed the safety limit (the paper "
        "protocol runs on; a trainer's episode ends there): the gap `max_i |a_i - a_v,i|` "
        "between the executed action and pi_v's mode action at that state, its mean and the "
        "share of steps above each threshold.",
        "",
        head,
        "|" + " --- |" * (5 + len(thresholds)),
    ]
    for row, r in result["rows"].items():
        shares = "".join(f" {100 * r['share_above'][t]:.1f}% |" for t in thresholds)
        lines.append(f"| {row} | {r['episodes']} | {r['stopped']} | {r['steps']} | "
                     f"{r['mean_gap']:.3f} |{shares}")  # fmt: skip
    return "\n".join(lines) + "\n"


def run(argv: Sequence[str] | None = None) -> dict:
    """The command line (see the module docstring)."""
    import shlex
    import sys

    from fcvp_rl.checkpoint import git_commit
    from fcvp_rl.figure import build_methods, figure_rows
    from fcvp_rl.report import write_generated
    from fcvp_rl.splits import schedule

    parser = argparse.ArgumentParser(prog="python -m fcvp_rl.reach", description=__doc__)
    parser.add_argument("run", type=Path, help="a fcvp-rl figure folder (its config.yaml)")
    parser.add_argument("rows", nargs="+", help="rows of that figure: heads behind pi_v")
    parser.add_argument("--regions", type=int, nargs="+", default=list(range(len(REGIONS))))
    parser.add_argument("--out", type=Path, default=None, help="default: <run>/reach")
    args = parser.parse_args(argv)
    cfg = OmegaConf.load(args.run / "config.yaml")
    unknown = sorted(set(args.rows) - set(figure_rows(cfg)))
    if unknown:
        raise SystemExit(f"{args.run} has no rows {unknown}")
    parts = json.loads((args.run / "metrics.json").read_text())["meta"]["parts"]
    methods = build_methods(cfg, parts)
    seed = int((cfg.seeds or [cfg.seed])[0])
    episodes = schedule(cfg.split, str(cfg.size or cfg.scale.name), regions=args.regions)
    options = schedule_env_options(OmegaConf.to_container(cfg.env, resolve=True))
    physics = OmegaConf.to_container(cfg.env.physics, resolve=True)
    rows = {}
    for row in args.rows:
        rows[row] = summarize(action_gaps(methods[row], physics, episodes, options, seed))
        print(row, rows[row], flush=True)
    result = {
        "reach": True,  # what tells this folder's metrics.json from a figure's
        "command": shlex.join(["python", "-m", "fcvp_rl.reach", *(argv or sys.argv[1:])]),
        "commit": git_commit(),
        "split": cfg.split,
        "seed": seed,
        "regions": [REGIONS[r] for r in args.regions],
        "rows": rows,
    }
    out = args.out or args.run / "reach"
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    write_generated(out / "card.md", card_markdown(result))
    return result


if __name__ == "__main__":
    run()
