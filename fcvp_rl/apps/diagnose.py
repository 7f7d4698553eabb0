"""``fcvp-rl diagnose force_model=<ckpt>`` (``configs/diagnose.yaml``): a force model's
ranking and thresholding of candidates against the simulator's, at states of the vision
policy's rollouts (:mod:`fcvp_rl.engine.diagnose`); writes the card, ``metrics.json`` and
plots."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from fcvp_rl.baselines.fcvp import load_force_model
from fcvp_rl.baselines.vision_only import load_actor
from fcvp_rl.core.checkpoint import git_commit
from fcvp_rl.engine.diagnose import sample_states, scores, write_plots
from fcvp_rl.engine.rollout import schedule_env, schedule_env_options
from fcvp_rl.engine.splits import schedule
from fcvp_rl.reporting.diagnostics import diagnose_card
from fcvp_rl.reporting.files import write_generated


def run(cfg, out: str | Path | None = None) -> dict[str, Any]:
    """``fcvp-rl diagnose force_model=<ckpt>``: :func:`sample_states` on a schedule,
    :func:`scores`, and the card, ``metrics.json`` and plots.

    Args:
        cfg: the composed ``configs/diagnose.yaml``.
        out: the folder written; ``None``: hydra's run folder.

    Returns:
        What ``metrics.json`` holds: ``scores`` and ``meta``.
    """
    commit, start = git_commit(), time.perf_counter()
    command = "fcvp-rl diagnose"  # called as a function: no command line
    if out is None:
        out = HydraConfig.get().runtime.output_dir
        command = " ".join([command, *sys.argv[1:]])  # fcvp_rl.cli: the overrides as typed
    out = Path(out)
    env_cfg = OmegaConf.to_container(cfg.env, resolve=True)
    options = {**schedule_env_options(env_cfg), "stop_at_limit": False}
    episodes = schedule(cfg.split, cfg.size, regions=list(cfg.regions), garments=list(cfg.garments))
    device = torch.device("cpu")
    model = load_force_model(cfg.force_model, device)
    batches = []
    with torch.no_grad():
        for first in range(0, len(episodes), cfg.num_envs):
            chunk = episodes[first : first + cfg.num_envs]
            env = schedule_env(env_cfg["physics"], chunk, len(chunk), int(cfg.seed), options)
            actor = load_actor(cfg.policy, env)
            batches.append(sample_states(env, actor, model, int(cfg.every), int(cfg.num_candidates),
                                         float(cfg.uniform_prob), int(cfg.seed)))  # fmt: skip
    rows = {k: torch.cat([b[k] for b in batches]) for k in batches[0]}
    tau = float(env.task_config.tau if cfg.tau is None else cfg.tau)
    safe = ~rows["passed"]
    meta = {
        "force_model": str(cfg.force_model),
        "policy": str(cfg.policy),
        "physics": env_cfg["physics"]["name"],
        "split": cfg.split,
        "size": cfg.size,
        "episodes": len(episodes),
        "states": int(rows["true"].shape[0]),
        "states_before_limit": int(safe.sum()),
        "safety_limit": float(env.task_config.safety_limit),
        "every": int(cfg.every),
        "num_candidates": int(cfg.num_candidates),
        "uniform_prob": float(cfg.uniform_prob),
        "tau": tau,
        "seed": int(cfg.seed),
        "env_options": options,
        "command": command,
        "git_commit": commit,
        "wall_time_s": round(time.perf_counter() - start, 1),
    }
    before = scores({k: v[safe] for k, v in rows.items()}, tau) if safe.any() else {}
    result = {"scores": scores(rows, tau), "scores_before_limit": before, "meta": meta}
    (out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    write_plots(out, rows, tau)
    write_generated(out / "card.md", diagnose_card(result))
    print(diagnose_card(result))
    return result


__all__ = ["run"]
