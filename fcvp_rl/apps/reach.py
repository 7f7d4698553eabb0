"""``python -m fcvp_rl.apps.reach <figure run folder> <row> [<row> ...] [--out DIR]``: how far
the heads' executed actions stray from pi_v's on a figure's episodes
(:mod:`fcvp_rl.engine.reach`), run again as the figure ran them (its ``config.yaml``:
schedule, env options, trained parts; its first seed); writes ``metrics.json`` and
``card.md`` (generated from ``metrics.json`` by
:func:`~fcvp_rl.reporting.diagnostics.reach_card`; a discussion below it is kept)."""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from omegaconf import OmegaConf

from fcvp_rl.baselines.sim_b_heads import HeadMethod
from fcvp_rl.core.checkpoint import git_commit
from fcvp_rl.engine.evaluate import config_seeds
from fcvp_rl.engine.reach import action_gaps, by_region
from fcvp_rl.engine.rollout import schedule_env_options
from fcvp_rl.pipeline.rows import build_methods, figure_rows, figure_schedule
from fcvp_rl.reporting.diagnostics import reach_card
from fcvp_rl.reporting.files import FILES, write_generated


def run(argv: Sequence[str] | None = None) -> dict:
    """The command line (see the module docstring); ``argv``: its arguments (default
    ``sys.argv[1:]``)."""
    parser = argparse.ArgumentParser(prog="python -m fcvp_rl.apps.reach", description=__doc__)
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
        "command": shlex.join(["python", "-m", "fcvp_rl.apps.reach", *(argv or sys.argv[1:])]),
        "commit": commit,
        "split": cfg.split,
        "seed": seed,
        "rows": rows,
        "figure_stopped": figure_stopped,
    }
    out = args.out or args.run / "reach"
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    write_generated(out / "card.md", reach_card(result))
    return result


if __name__ == "__main__":
    run()
