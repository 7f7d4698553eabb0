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

``python -m fcvp_rl.reach <figure run folder> <row> [<row> ...] [--out DIR]`` runs rows of
a ``fcvp-rl figure`` folder (its ``config.yaml``: schedule, env options, trained parts)
again on its schedule with its first seed, as the figure ran them (the same episodes: the
card sets the safety stops beside the figure's ``episodes.csv``), and writes
``metrics.json`` and ``card.md`` (its generated part from ``metrics.json`` by
:func:`card_markdown`; a discussion below it is kept).
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf
from tensordict import TensorDictBase

from fcvp_rl.baselines.force_residual import ForceResidual
from fcvp_rl.baselines.sim_b_heads import HeadMethod
from fcvp_rl.evaluate import config_seeds, evaluate
from fcvp_rl.layout import REGIONS
from fcvp_rl.rollout import schedule_env_options
from fcvp_rl.transforms.vision import EXECUTED_KEY, VISION_ACTION_KEY

THRESHOLDS = (ForceResidual.residual_scale, 2 * ForceResidual.residual_scale)
"""Gaps whose shares are reported: force_residual's default reach, and twice it."""


def _gap(td: TensorDictBase) -> torch.Tensor:
    """Per env slot, ``max_i |a_i - a_v,i|`` of the step's executed action."""
    executed = td["next"].get(EXECUTED_KEY, td["action"])  # a residual's sum, else the action
    return (executed - td[VISION_ACTION_KEY]).abs().amax(-1)


def action_gaps(
    method: Any,
    physics: str | dict,
    episodes: Sequence,
    env_options: dict,
    num_envs: int = 16,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Runs ``method`` (a head behind ``pi_v``) once on every episode of a schedule by
    :func:`fcvp_rl.evaluate.evaluate` (the paper protocol: no safety stop), so with a
    figure's ``num_envs`` and seed the episodes are that figure's.

    Returns:
        Per episode, in schedule order: ``gap`` ``(n,)``, ``max_i |a_i - a_v,i|`` of each
        executed action before the force first passed the safety limit (the step that
        passed it included), and ``stopped``: it passed it.
    """
    options = {**env_options, "stop_at_limit": False}
    records, series = evaluate(method, physics, episodes, num_envs, seed, options,
                               progress=False, series={"action_gap": _gap})  # fmt: skip
    # the robot protocol's steps: up to the first past the safety limit (fcvp_rl.stats)
    return [{"gap": torch.tensor(steps["action_gap"][: record["robot_steps"]]),
             "stopped": record["would_stop"]}
            for record, steps in zip(records, series, strict=True)]  # fmt: skip


def summarize(gaps: Sequence[dict], thresholds: Sequence[float] = THRESHOLDS) -> dict:
    """The mean gap and the share of steps above each threshold, before the stop, over
    the episodes of ``gaps``."""
    gap = torch.cat([g["gap"] for g in gaps])
    return {
        "episodes": len(gaps),
        "stopped": sum(g["stopped"] for g in gaps),
        "steps": int(gap.numel()),
        "mean_gap": float(gap.mean()),
        "share_above": {str(t): float((gap > t).float().mean()) for t in thresholds},
    }


def by_region(gaps: Sequence[dict], episodes: Sequence) -> dict[str, dict]:
    """:func:`summarize` per region of the schedule, then over all of it (``"all"``)."""
    regions = dict.fromkeys(e.region for e in episodes)
    out = {REGIONS[r]: summarize([g for g, e in zip(gaps, episodes, strict=True) if e.region == r])
           for r in regions}  # fmt: skip
    return out | {"all": summarize(gaps)}


def card_markdown(result: dict) -> str:
    """The card's generated part: one row per policy and region, from ``metrics.json``."""
    first = next(iter(result["rows"].values()))["all"]
    thresholds = list(first["share_above"])
    head = ("| row | region | episodes | passed the safety limit (the figure's) | "
            "steps before it | mean gap |")  # fmt: skip
    head += "".join(f" gap > {t} |" for t in thresholds)
    lines = [
        f"# How far each head's executed action strays from pi_v's ({result['split']} "
        f"split, seed {result['seed']})",
        "",
        f"`{result['command']}` at commit `{result['commit']}`.",
        "",
        "The figure's episodes, run again: per step before the episode's force first "
        "passed the safety limit (the paper protocol runs on; a trainer's episode ends "
        "there), the gap `max_i |a_i - a_v,i|` between the executed action and pi_v's "
        "mode action at that state; its mean and the share of steps above each threshold. "
        "In brackets, the episodes that passed the limit in the figure's own run.",
        "",
        head,
        "|" + " --- |" * (6 + len(thresholds)),
    ]
    for row, regions in result["rows"].items():
        for region, r in regions.items():
            shares = "".join(f" {100 * r['share_above'][t]:.1f}% |" for t in thresholds)
            figure = result["figure_stopped"][row][region]
            lines.append(f"| {row} | {region} | {r['episodes']} | {r['stopped']} ({figure}) | "
                         f"{r['steps']} | {r['mean_gap']:.3f} |{shares}")  # fmt: skip
    return "\n".join(lines) + "\n"


def run(argv: Sequence[str] | None = None) -> dict:
    """The command line (see the module docstring)."""
    import shlex
    import sys

    from fcvp_rl.checkpoint import git_commit
    from fcvp_rl.figure import build_methods, figure_rows, figure_schedule
    from fcvp_rl.report import FILES, write_generated

    parser = argparse.ArgumentParser(prog="python -m fcvp_rl.reach", description=__doc__)
    parser.add_argument("run", type=Path, help="a fcvp-rl figure folder (its config.yaml)")
    parser.add_argument("rows", nargs="+", help="rows of that figure: heads behind pi_v")
    parser.add_argument("--out", type=Path, default=None, help="default: <run>/reach")
    args = parser.parse_args(argv)
    cfg = OmegaConf.load(args.run / "config.yaml")
    unknown = sorted(set(args.rows) - set(figure_rows(cfg)))
    if unknown:
        raise SystemExit(f"{args.run} has no rows {unknown}")
    parts = json.loads((args.run / "metrics.json").read_text())["meta"]["parts"]
    methods = build_methods(cfg, parts)
    alone = [row for row in args.rows if not isinstance(methods[row], HeadMethod)]
    if alone:
        raise SystemExit(f"rows {alone} act without pi_v behind them: only the sim-B heads' "
                         "rows have a gap to measure")  # fmt: skip
    seed = config_seeds(cfg)[0]
    commit = git_commit()  # the code that runs, whatever lands while it does
    episodes = figure_schedule(cfg)[1]
    options = schedule_env_options(OmegaConf.to_container(cfg.env, resolve=True))
    physics = OmegaConf.to_container(cfg.env.physics, resolve=True)
    with open(args.run / FILES["episodes"]) as f:
        records = [r for r in csv.DictReader(f) if r["seed"] == str(seed)]
    rows, figure_stopped = {}, {}
    for row in args.rows:
        gaps = action_gaps(methods[row], physics, episodes, options, int(cfg.num_envs), seed)
        rows[row] = by_region(gaps, episodes)
        mine = [r for r in records if r["policy"] == row]
        figure_stopped[row] = {region: sum(r["would_stop"] == "True" for r in mine
                                           if region in ("all", r["region_name"]))
                               for region in rows[row]}  # fmt: skip
        print(row, rows[row]["all"], flush=True)
    result = {
        "reach": True,  # what tells this folder's metrics.json from a figure's
        "command": shlex.join(["python", "-m", "fcvp_rl.reach", *(argv or sys.argv[1:])]),
        "commit": commit,
        "split": cfg.split,
        "seed": seed,
        "rows": rows,
        "figure_stopped": figure_stopped,
    }
    out = args.out or args.run / "reach"
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    write_generated(out / "card.md", card_markdown(result))
    return result


if __name__ == "__main__":
    run()
